#include "vtk_cell_writer.h"

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>

bool BGK::write_vtk_cells(const std::string &path, const std::string &title, const int n[3], const double origin[3],
                          const double spacing[3], const std::vector<VtkCellField> &fields, std::string &why)
{
  FILE *fp = std::fopen(path.c_str(), "wb");
  if (!fp) {
    why = std::strerror(errno);
    return false;
  }
  const long ncells = long(n[0]) * n[1] * n[2];
  std::fprintf(fp, "# vtk DataFile Version 3.0\n%s\nBINARY\nDATASET STRUCTURED_POINTS\n", title.c_str());
  std::fprintf(fp, "DIMENSIONS %d %d %d\n", n[0] + 1, n[1] + 1, n[2] + 1);
  std::fprintf(fp, "ORIGIN %.17g %.17g %.17g\nSPACING %.17g %.17g %.17g\n", origin[0], origin[1], origin[2],
               spacing[0], spacing[1], spacing[2]);
  std::fprintf(fp, "CELL_DATA %ld\n", ncells);
  std::vector<uint64_t> big_endian;
  for (const VtkCellField &f : fields) {
    if (f.components == 3) std::fprintf(fp, "VECTORS %s double\n", f.name.c_str());
    else std::fprintf(fp, "SCALARS %s double 1\nLOOKUP_TABLE default\n", f.name.c_str());
    big_endian.resize(f.values.size());
    for (size_t k = 0; k < f.values.size(); k++) {
      uint64_t bits;
      std::memcpy(&bits, &f.values[k], sizeof bits);
      big_endian[k] = __builtin_bswap64(bits);  // legacy VTK binary is big-endian
    }
    std::fwrite(big_endian.data(), sizeof(uint64_t), big_endian.size(), fp);
    std::fprintf(fp, "\n");
  }
  const bool ok = std::ferror(fp) == 0;
  if (std::fclose(fp) != 0 || !ok) {
    why = "write error";
    return false;
  }
  return true;
}
