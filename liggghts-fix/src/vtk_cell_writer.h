/* Writes cell data of a regular grid as a legacy binary VTK file
   (DATASET STRUCTURED_POINTS), which ParaView and pyvista read. */

#ifndef BGK_VTK_CELL_WRITER_H
#define BGK_VTK_CELL_WRITER_H

#include <string>
#include <vector>

namespace BGK {

struct VtkCellField {
  std::string name;
  int components;               // 1 = scalar, 3 = vector
  std::vector<double> values;   // ncells * components, x fastest
};

// Returns false (and sets `why`) if the file cannot be written.
bool write_vtk_cells(const std::string &path, const std::string &title, const int n[3], const double origin[3],
                     const double spacing[3], const std::vector<VtkCellField> &fields, std::string &why);

}  // namespace BGK

#endif
