/* ----------------------------------------------------------------------
   fix wall/reflect -- see fix_wall_reflect.h and doc/fix_wall_reflect.md.
------------------------------------------------------------------------- */

#include "fix_wall_reflect.h"

#include "checked_args.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_property_atom.h"
#include "modify.h"

#include <cstring>
#include <string>

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

const char *const kCommand = "fix wall/reflect";
const char *const kFaces[6] = {"xlo", "xhi", "ylo", "yhi", "zlo", "zhi"};
// restart data: version, then the momentum given so far (3)
const double kRestartVersion = 1.0;
const int kRestartValues = 4;

}  // namespace

FixWallReflect::FixWallReflect(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), fix_count(nullptr), momentum_local{0.0, 0.0, 0.0}, momentum_all{0.0, 0.0, 0.0},
    reduced(false)
{
  BGK::ArgParser parse(error, kCommand);
  if (!domain->box_exist) parse.fail("the simulation box must exist (define the fix after read_data or create_box)");
  if (domain->triclinic) parse.fail("needs an orthogonal box");

  bool seen[6] = {false, false, false, false, false, false};
  int iarg = 3;
  while (iarg < narg) {
    const std::string key = arg[iarg];
    int face = -1;
    for (int f = 0; f < 6; f++)
      if (key == kFaces[f]) face = f;
    if (face >= 0) {
      parse.need(iarg, narg, 1, kFaces[face], "EDGE or a position");
      if (seen[face]) parse.fail(key + " given twice");
      seen[face] = true;
      const int dim = face / 2;
      const int side = face % 2 ? 1 : -1;
      if (domain->periodicity[dim])
        parse.fail(key + ": the box is periodic in " + std::string(1, "xyz"[dim]) + ", a wall needs a fixed boundary");
      const double lo = domain->boxlo[dim], hi = domain->boxhi[dim];
      double coord;
      if (std::strcmp(arg[iarg + 1], "EDGE") == 0) {
        coord = side < 0 ? lo : hi;
      } else {
        coord = parse.real(key.c_str(), arg[iarg + 1], BGK::RealRange{lo, hi, false, false});
      }
      walls.push_back({dim, side, coord});
      iarg += 2;
    } else if (key == "units") {
      parse.need(iarg, narg, 1, "units", "box");
      const std::string v = arg[iarg + 1];
      if (v == "lattice") parse.fail("units = 'lattice': not supported, positions are in box units");
      if (v != "box") parse.fail("units = '" + v + "': expected 'box'");
      iarg += 2;
    } else {
      parse.fail("unknown keyword '" + key + "' (expected xlo, xhi, ylo, yhi, zlo, zhi or units)");
    }
  }
  if (walls.empty()) parse.fail("needs at least one wall (xlo, xhi, ylo, yhi, zlo or zhi with EDGE or a position)");
  for (const Wall &a : walls)
    for (const Wall &b : walls)
      if (a.dim == b.dim && a.side < 0 && b.side > 0 && !(a.coord < b.coord))
        parse.fail(std::string(kFaces[2 * a.dim]) + " = " + BGK::format_real(a.coord) + " must be below " +
                   kFaces[2 * a.dim + 1] + " = " + BGK::format_real(b.coord));

  restart_global = 1;
  vector_flag = 1;
  size_vector = 3;
  global_freq = 1;
  extvector = 1;
}

int FixWallReflect::setmask()
{
  return POST_INTEGRATE;
}

void FixWallReflect::init()
{
  if (!atom->rmass_flag && !atom->mass) BGK::ArgParser(error, kCommand).fail("needs per-atom or per-type masses");
  Fix *f = modify->find_fix_property("parcelCount", "property/atom", "scalar", 0, 0, kCommand, false);
  fix_count = static_cast<FixPropertyAtom *>(f);
}

void FixWallReflect::post_integrate()
{
  const int nlocal = atom->nlocal;
  const int *mask = atom->mask;
  const int *type = atom->type;
  double **x = atom->x;
  double **v = atom->v;
  const double *rmass = atom->rmass;
  const double *mass = atom->mass;
  const double *count = fix_count ? fix_count->vector_atom : nullptr;

  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    for (const Wall &w : walls) {
      const int d = w.dim;
      // beyond the wall: mirror the position, turn the velocity inward
      if ((w.side < 0 && x[i][d] < w.coord) || (w.side > 0 && x[i][d] > w.coord)) {
        x[i][d] = 2.0 * w.coord - x[i][d];
        if (v[i][d] * w.side > 0.0) {
          const double m = (rmass ? rmass[i] : mass[type[i]]) * (count ? count[i] : 1.0);
          momentum_local[d] -= 2.0 * m * v[i][d];
          v[i][d] = -v[i][d];
        }
      }
    }
  }
  reduced = false;
}

// Every rank calls write_restart (LIGGGHTS' write_restart: "all procs write
// fix info"), so the sum over ranks can be taken here; rank 0 writes it.
void FixWallReflect::write_restart(FILE *fp)
{
  double total[3];
  MPI_Allreduce(momentum_local, total, 3, MPI_DOUBLE, MPI_SUM, world);
  if (comm->me != 0) return;
  const double list[kRestartValues] = {kRestartVersion, total[0], total[1], total[2]};
  int size = kRestartValues * sizeof(double);
  fwrite(&size, sizeof(int), 1, fp);
  fwrite(list, sizeof(double), kRestartValues, fp);
}

// Every rank reads the sum; rank 0 carries it on, so the sum over ranks is kept
void FixWallReflect::restart(char *buf)
{
  const double *list = reinterpret_cast<const double *>(buf);
  if (list[0] != kRestartVersion)
    BGK::ArgParser(error, kCommand).fail("restart file written by an incompatible version of this fix");
  for (int d = 0; d < 3; d++) momentum_local[d] = comm->me == 0 ? list[1 + d] : 0.0;
  reduced = false;
}

double FixWallReflect::compute_vector(int n)
{
  if (!reduced) {
    MPI_Allreduce(momentum_local, momentum_all, 3, MPI_DOUBLE, MPI_SUM, world);
    reduced = true;
  }
  return momentum_all[n];
}
