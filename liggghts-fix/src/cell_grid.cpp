#include "cell_grid.h"

#include <algorithm>
#include <cmath>

using namespace BGK;

RegularCellGrid::RegularCellGrid(int nx, int ny, int nz) : n_{nx, ny, nz}, n_real_{double(nx), double(ny), double(nz)}
{
}

bool RegularCellGrid::update(const Decomposition &dec)
{
  bool changed = !updated_;
  updated_ = true;
  for (int d = 0; d < 3; d++) {
    lo_[d] = dec.boxlo[d];
    h_[d] = dec.prd[d] / n_[d];
    inv_h_[d] = n_[d] / dec.prd[d];
    periodic_[d] = dec.periodic[d];

    // Owner of a cell index: the processor slab containing the cell centre.
    proc_coord_[d].resize(n_[d]);
    int p = 0;
    const int np = dec.procgrid[d];
    owned_lo_[d] = 0;
    owned_hi_[d] = -1;
    bool found = false;
    for (int i = 0; i < n_[d]; i++) {
      const double centre = (i + 0.5) / n_[d];
      while (p < np - 1 && centre >= dec.split[d][p + 1]) p++;
      changed = changed || proc_coord_[d][i] != p;
      proc_coord_[d][i] = p;
      if (p == dec.myloc[d]) {
        if (!found) owned_lo_[d] = i;
        owned_hi_[d] = i;
        found = true;
      }
    }
  }
  grid2proc_ = dec.grid2proc;
  // the ranks at the processor-grid positions (another processor grid, or
  // the same with other ranks, moves cells to other owners)
  const std::size_t nranks = std::size_t(dec.procgrid[0]) * dec.procgrid[1] * dec.procgrid[2];
  changed = changed || ranks_.size() != nranks;
  ranks_.resize(nranks);
  std::size_t r = 0;
  for (int i = 0; i < dec.procgrid[0]; i++)
    for (int j = 0; j < dec.procgrid[1]; j++)
      for (int k = 0; k < dec.procgrid[2]; k++, r++) {
        changed = changed || ranks_[r] != grid2proc_[i][j][k];
        ranks_[r] = grid2proc_[i][j][k];
      }
  return changed;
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

int SlotLocator::exact_slot(const RegularCellGrid &grid, const CellWindow &window, const double *x)
{
  int ijk[3];
  if (!grid.locate(x, ijk) || !window.contains(ijk)) return -1;
  return window.slot(ijk);
}
