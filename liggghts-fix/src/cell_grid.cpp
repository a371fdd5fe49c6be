#include "cell_grid.h"

#include "comm.h"
#include "domain.h"

#include <algorithm>
#include <cmath>

using namespace BGK;

RegularCellGrid::RegularCellGrid(int nx, int ny, int nz) : n_{nx, ny, nz}, n_real_{double(nx), double(ny), double(nz)}
{
}

void RegularCellGrid::update(const LAMMPS_NS::Domain *domain, const LAMMPS_NS::Comm *comm)
{
  const int periodic[3] = {domain->xperiodic, domain->yperiodic, domain->zperiodic};
  const double *split[3] = {comm->xsplit, comm->ysplit, comm->zsplit};
  for (int d = 0; d < 3; d++) {
    lo_[d] = domain->boxlo[d];
    h_[d] = domain->prd[d] / n_[d];
    inv_h_[d] = n_[d] / domain->prd[d];
    periodic_[d] = periodic[d] != 0;

    // Owner of a cell index: the processor slab containing the cell centre.
    proc_coord_[d].resize(n_[d]);
    int p = 0;
    const int np = comm->procgrid[d];
    owned_lo_[d] = 0;
    owned_hi_[d] = -1;
    bool found = false;
    for (int i = 0; i < n_[d]; i++) {
      const double centre = (i + 0.5) / n_[d];
      while (p < np - 1 && centre >= split[d][p + 1]) p++;
      proc_coord_[d][i] = p;
      if (p == comm->myloc[d]) {
        if (!found) owned_lo_[d] = i;
        owned_hi_[d] = i;
        found = true;
      }
    }
  }
  grid2proc_ = comm->grid2proc;
}

int RegularCellGrid::outside(int i, int d) const
{
  if (periodic_[d]) {
    i %= n_[d];
    return i < 0 ? i + n_[d] : i;
  }
  return std::min(std::max(i, 0), n_[d] - 1);
}

int RegularCellGrid::outside_floor(double f, int d) const
{
  if (!(f >= -n_real_[d] && f < 2.0 * n_real_[d])) return -1;
  int i = static_cast<int>(f);
  i -= (f < i);  // floor for negative f
  return (i < 0 || i >= n_[d]) ? outside(i, d) : i;
}

void RegularCellGrid::indices(CellId id, int ijk[3]) const
{
  ijk[0] = static_cast<int>(id % n_[0]);
  id /= n_[0];
  ijk[1] = static_cast<int>(id % n_[1]);
  ijk[2] = static_cast<int>(id / n_[1]);
}

int RegularCellGrid::owner(const int ijk[3]) const
{
  return grid2proc_[proc_coord_[0][ijk[0]]][proc_coord_[1][ijk[1]]][proc_coord_[2][ijk[2]]];
}
