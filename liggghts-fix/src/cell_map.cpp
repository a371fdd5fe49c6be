#include "cell_map.h"

#include <algorithm>
#include <cmath>

using namespace BGK;

double CellMap::memory_usage_base() const
{
  return double(cell_.capacity() * sizeof(CellId) +
                (owner_.capacity() + active_.capacity() + first_.capacity()) * sizeof(int));
}

/* ----------------------------------------------------------------------
   Grid cells
------------------------------------------------------------------------- */

void GridCellMap::update(const Decomposition &dec)
{
  if (grid_.update(dec)) set_owners();
  inv_volume_ = 1.0 / grid_.cell_volume();
}

// The owner of every window slot (after a new window or decomposition).
void GridCellMap::set_owners()
{
  const int *lo = window_.lo, *hi = window_.hi;
  int ijk[3], slot = 0;
  for (ijk[2] = lo[2]; ijk[2] <= hi[2]; ijk[2]++)
    for (ijk[1] = lo[1]; ijk[1] <= hi[1]; ijk[1]++)
      for (ijk[0] = lo[0]; ijk[0] <= hi[0]; ijk[0]++) owner_[slot++] = grid_.owner(ijk);
}

double GridCellMap::memory_usage() const
{
  return memory_usage_base() + double(stamp_.capacity() * sizeof(unsigned));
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
    if (!parcels.in_group(i)) continue;
    int ijk[3];
    if (!grid_.locate(parcels.position(i), ijk)) return i;
    for (int d = 0; d < 3; d++) {
      lo[d] = std::min(lo[d], ijk[d]);
      hi[d] = std::max(hi[d], ijk[d]);
    }
  }
  lay_window(lo, hi);
  return bin_window(parcels, slot);  // -1: the window holds every parcel's cell
}

// Slots in the current window; the index of the first parcel outside it, or
// -1. The active slots of this pass are appended (none are yet).
int GridCellMap::bin_window(const LocalParcels &parcels, int *slot)
{
  // room for every slot and one more: each parcel writes at the end of the
  // list, and a slot's first parcel moves the end past what it wrote
  active_.resize(window_.nslots() + 1);
  first_.resize(active_.size());
  return parcels.mask ? scan_window<false>(parcels, slot) : scan_window<true>(parcels, slot);
}

// ALL: every atom is a parcel (no mask). A loop of its own rather than a
// test of the mask pointer per atom, which costs this loop half its speed.
template <bool ALL> int GridCellMap::scan_window(const LocalParcels &parcels, int *slot)
{
  const int n = parcels.n, bit = parcels.groupbit;
  const int *mask = parcels.mask;
  const double *x = parcels.x;
  const SlotLocator locator(grid_, window_);
  int *active = active_.data(), *first = first_.data();
  unsigned *stamp = stamp_.data();
  const unsigned pass = pass_;
  int nactive = 0, outside = -1;
  for (int i = 0; i < n; i++, x += 3) {
    if (!ALL && !(mask[i] & bit)) {
      slot[i] = -1;
      continue;
    }
    int s = locator.inner_slot(x);
    if (s < 0 && (s = SlotLocator::exact_slot(grid_, window_, x)) < 0) {
      outside = i;
      break;
    }
    slot[i] = s;
    // a slot's first parcel of the pass activates it, without a branch
    // (which the first parcel of every cell would mispredict)
    const int fresh = stamp[s] != pass;
    stamp[s] = pass;
    active[nactive] = s;
    first[nactive] = i;
    nactive += fresh;
  }
  active_.resize(nactive);
  first_.resize(nactive);
  return outside;
}

// The window always holds the owned cells.
int GridCellMap::owned_slot(CellId cell)
{
  int ijk[3];
  grid_.indices(cell, ijk);
  const int slot = window_.slot(ijk);
  if (stamp_[slot] != pass_) {
    stamp_[slot] = pass_;
    active_.push_back(slot);
    first_.push_back(-1);
  }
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

// A new window for [lo, hi], with no active slots, and its cells' ids and
// owners. The old bookkeeping is released first, so that a smaller window
// returns the memory.
void GridCellMap::lay_window(const int lo[3], const int hi[3])
{
  int new_lo[3], new_hi[3];
  window_bounds(grid_, lo, hi, new_lo, new_hi);
  window_.set(new_lo, new_hi);
  const std::size_t n = nslots();
  std::vector<CellId>().swap(cell_);
  std::vector<int>().swap(owner_);
  std::vector<unsigned>().swap(stamp_);
  std::vector<int>().swap(active_);
  std::vector<int>().swap(first_);
  layout_++;
  passes_since_fit_ = 0;
  cell_.resize(n);
  owner_.resize(n);
  stamp_.assign(n, 0);
  pass_ = 1;
  int ijk[3], slot = 0;
  for (ijk[2] = new_lo[2]; ijk[2] <= new_hi[2]; ijk[2]++)
    for (ijk[1] = new_lo[1]; ijk[1] <= new_hi[1]; ijk[1]++)
      for (ijk[0] = new_lo[0]; ijk[0] <= new_hi[0]; ijk[0]++) cell_[slot++] = grid_.id(ijk);
  set_owners();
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
  active_.clear();
  first_.clear();
  if (++pass_ == 0) {  // the stamps wrapped around (after 2^32 passes): none may look active
    std::fill(stamp_.begin(), stamp_.end(), 0u);
    pass_ = 1;
  }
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
    if (!parcels.in_group(i)) {
      slot[i] = -1;
      continue;
    }
    const double id = cfd[i][id_column_];
    if (!(id >= 0.0)) {  // outside the CFD mesh, or not yet exchanged
      slot[i] = -1;
      continue;
    }
    const int s = slot_of(CellId(id), i);
    volume_[s] += cfd[i][volume_column_];
    slot[i] = s;
  }
  return -1;
}

// Slot of a CFD cell, activated on first use in this pass: slots are
// numbered in that order, from 0 in every pass.
int CoupledCellMap::slot_of(CellId cell, int parcel)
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
    first_.push_back(parcel);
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
  first_.clear();
  slot_of_cell_.clear();
}

double CoupledCellMap::memory_usage() const
{
  // a node per cell plus the bucket array (libstdc++'s layout, about)
  const double node = sizeof(void *) + sizeof(std::pair<const CellId, int>) + sizeof(std::size_t);
  return memory_usage_base() + double(volume_.capacity() * sizeof(double)) +
      double(slot_of_cell_.size()) * node + double(slot_of_cell_.bucket_count() * sizeof(void *));
}
