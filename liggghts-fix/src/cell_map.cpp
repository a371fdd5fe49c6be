#include "cell_map.h"

#include <algorithm>
#include <cmath>

using namespace BGK;

double CellMap::memory_usage() const
{
  return double(cell_.capacity() * sizeof(CellId) + (owner_.capacity() + active_.capacity()) * sizeof(int));
}

/* ----------------------------------------------------------------------
   Grid cells
------------------------------------------------------------------------- */

void GridCellMap::update(const Decomposition &dec)
{
  grid_.update(dec);
  inv_volume_ = 1.0 / grid_.cell_volume();
}

// The cells this rank owns, [lo, hi] (lo = n, hi = -1 along a direction in
// which it owns none); true if the window holds them.
bool GridCellMap::owned_cells(int lo[3], int hi[3]) const
{
  bool inside = true;
  for (int d = 0; d < 3; d++) {
    lo[d] = grid_.owned_lo(d);
    hi[d] = grid_.owned_hi(d);
    if (hi[d] < lo[d]) {  // owns no cells along d
      lo[d] = grid_.n(d);
      hi[d] = -1;
    } else if (lo[d] < window_.lo[d] || hi[d] > window_.hi[d]) {
      inside = false;
    }
  }
  return inside;
}

// The window must hold the rank's owned cells and every parcel's cell; when
// it does not, it is rebuilt around them and the parcels binned again.
int GridCellMap::bin(const LocalParcels &parcels, int *slot)
{
  int lo[3], hi[3];
  if (owned_cells(lo, hi) && window_.nslots() > 0 && bin_window(parcels, slot) < 0) return -1;

  // bounding box of owned cells and parcels, then a new window
  for (int i = 0; i < parcels.n; i++) {
    if (!(parcels.mask[i] & parcels.groupbit)) continue;
    int ijk[3];
    if (!grid_.locate(parcels.x[i], ijk)) return i;
    for (int d = 0; d < 3; d++) {
      lo[d] = std::min(lo[d], ijk[d]);
      hi[d] = std::max(hi[d], ijk[d]);
    }
  }
  lay_window(lo, hi);
  return bin_window(parcels, slot);  // -1: the window holds every parcel's cell
}

// Slots in the current window; the index of the first parcel outside it, or -1.
int GridCellMap::bin_window(const LocalParcels &parcels, int *slot)
{
  const int n = parcels.n, bit = parcels.groupbit;
  const int *mask = parcels.mask;
  const double *const *x = parcels.x;
  const SlotLocator locator(grid_, window_);
  for (int i = 0; i < n; i++) {
    if (!(mask[i] & bit)) {
      slot[i] = -1;
      continue;
    }
    const int s = locator.slot(x[i]);
    if (s < 0) return i;
    if (cell_[s] < 0) activate(s);
    slot[i] = s;
  }
  return -1;
}

// Marks a slot as holding parcels this pass.
void GridCellMap::activate(int slot)
{
  int ijk[3];
  window_.indices(slot, ijk);
  cell_[slot] = grid_.id(ijk);
  owner_[slot] = grid_.owner(ijk);
  active_.push_back(slot);
}

// The window always holds the owned cells.
int GridCellMap::owned_slot(CellId cell)
{
  int ijk[3];
  grid_.indices(cell, ijk);
  const int slot = window_.slot(ijk);
  if (cell_[slot] < 0) activate(slot);
  return slot;
}

// The window covering [lo, hi] plus a margin, so that drifting parcels do
// not re-allocate it every step.
static void window_bounds(const RegularCellGrid &grid, const int lo[3], const int hi[3], int new_lo[3],
                          int new_hi[3])
{
  for (int d = 0; d < 3; d++) {
    if (hi[d] < lo[d]) {  // no parcels and no owned cells: a single cell
      new_lo[d] = new_hi[d] = 0;
      continue;
    }
    new_lo[d] = std::max(0, lo[d] - GridCellMap::kWindowMargin);
    new_hi[d] = std::min(grid.n(d) - 1, hi[d] + GridCellMap::kWindowMargin);
  }
}

// A new window for [lo, hi], with no active slots. The old bookkeeping is
// released first, so that a smaller window returns the memory.
void GridCellMap::lay_window(const int lo[3], const int hi[3])
{
  int new_lo[3], new_hi[3];
  window_bounds(grid_, lo, hi, new_lo, new_hi);
  window_.set(new_lo, new_hi);
  const std::size_t n = nslots();
  std::vector<CellId>().swap(cell_);
  std::vector<int>().swap(owner_);
  active_.clear();
  layout_++;
  passes_since_fit_ = 0;
  cell_.assign(n, -1);
  owner_.assign(n, -1);
}

// A window much larger than its cells in use (after parcels wrapped a
// periodic seam, or left the rank) is rebuilt for them, every
// kWindowFitEvery passes: true if it was. At most one rebuild per
// kWindowFitEvery passes comes from here, so parcels going back and forth
// cost little.
bool GridCellMap::fit_window()
{
  int lo[3], hi[3];
  owned_cells(lo, hi);
  for (int slot : active_) {
    int ijk[3];
    window_.indices(slot, ijk);
    for (int d = 0; d < 3; d++) {
      lo[d] = std::min(lo[d], ijk[d]);
      hi[d] = std::max(hi[d], ijk[d]);
    }
  }
  int new_lo[3], new_hi[3];
  window_bounds(grid_, lo, hi, new_lo, new_hi);
  double needed = 1.0;
  for (int d = 0; d < 3; d++) needed *= new_hi[d] - new_lo[d] + 1;
  if (1.25 * needed >= double(window_.nslots())) return false;  // a quarter more than needed is kept
  lay_window(lo, hi);
  return true;
}

void GridCellMap::end_pass()
{
  if (++passes_since_fit_ >= kWindowFitEvery) {
    passes_since_fit_ = 0;
    if (fit_window()) return;  // laid out anew: nothing active
  }
  for (int slot : active_) cell_[slot] = -1;
  active_.clear();
}

// The owned cells and the margin of a new window around them.
double GridCellMap::min_slots() const
{
  double cells = 1.0;
  for (int d = 0; d < 3; d++) {
    const int lo = grid_.owned_lo(d), hi = grid_.owned_hi(d);
    if (hi >= lo) cells *= std::min(grid_.n(d), hi - lo + 1 + 2 * kWindowMargin);
  }
  return cells;
}

/* ----------------------------------------------------------------------
   CFD cells
------------------------------------------------------------------------- */

CoupledCellMap::CoupledCellMap(std::function<double **()> rows, int id_column, int volume_column, int me) :
    rows_(std::move(rows)), id_column_(id_column), volume_column_(volume_column), me_(me)
{
}

// The CFD side places the parcel: any finite position may be in a cell.
bool CoupledCellMap::holds(const double *x) const
{
  return std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]);
}

int CoupledCellMap::bin(const LocalParcels &parcels, int *slot)
{
  double **cfd = rows_();
  for (int i = 0; i < parcels.n; i++) {
    if (!(parcels.mask[i] & parcels.groupbit)) {
      slot[i] = -1;
      continue;
    }
    const double id = cfd[i][id_column_];
    if (!(id >= 0.0)) {  // outside the CFD mesh, or not yet exchanged
      slot[i] = -1;
      continue;
    }
    const int s = slot_of(CellId(id));
    volume_[s] += cfd[i][volume_column_];
    slot[i] = s;
  }
  return -1;
}

// Slot of a CFD cell, activated on first use in this pass: slots are
// numbered in that order, from 0 in every pass.
int CoupledCellMap::slot_of(CellId cell)
{
  const auto found = slot_of_cell_.emplace(cell, int(slot_of_cell_.size()));
  const int slot = found.first->second;
  if (found.second) {
    const std::size_t n = std::size_t(slot) + 1;
    if (cell_.size() < n) {
      cell_.resize(n, -1);
      owner_.resize(n, -1);
      volume_.resize(n, 0.0);
    }
    cell_[slot] = cell;
    owner_[slot] = me_;  // until the exchange finds the lowest rank with parcels in it
    active_.push_back(slot);
  }
  return slot;
}

void CoupledCellMap::add_values(double *sums, int stride, int offset) const
{
  for (int slot : active_) sums[std::size_t(slot) * stride + offset] += volume_[slot];
}

void CoupledCellMap::end_pass()
{
  for (int slot : active_) {
    cell_[slot] = -1;
    volume_[slot] = 0.0;
  }
  active_.clear();
  slot_of_cell_.clear();
}

double CoupledCellMap::memory_usage() const
{
  // a node per cell plus the bucket array (libstdc++'s layout, about)
  const double node = sizeof(void *) + sizeof(std::pair<const CellId, int>) + sizeof(std::size_t);
  return CellMap::memory_usage() + double(volume_.capacity() * sizeof(double)) +
      double(slot_of_cell_.size()) * node + double(slot_of_cell_.bucket_count() * sizeof(void *));
}
