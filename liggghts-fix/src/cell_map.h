/* ----------------------------------------------------------------------
   The collision cells of fix bgk/collision: which cell each parcel is in,
   which rank owns a cell, and a cell's volume.

   A map gives every local parcel a slot, an index into this rank's per-cell
   arrays (the fix's sums and cell state); the slots holding parcels in a
   pass are its active slots. Per slot the map knows the global cell id and
   the owner rank, which CellExchange needs to complete the sums. The fix
   sizes its per-slot arrays to nslots() after every call that may add slots
   (bin, owned_slot, end_pass) and starts them from zero when layout()
   changed.

     GridCellMap     a regular grid over the box (`grid nx ny nz`)
     CoupledCellMap  the CFD cells fix cfd/coupling received for each parcel
                     (`cells coupled ID`)

   The maps use no LIGGGHTS class, so that they are tested on their own
   (liggghts-fix/tests/test_cell_maps.cpp).
------------------------------------------------------------------------- */

#ifndef BGK_CELL_MAP_H
#define BGK_CELL_MAP_H

#include "cell_grid.h"

#include <cstddef>
#include <functional>
#include <unordered_map>
#include <vector>

namespace BGK {

// The local atoms to put into cells: those with (mask & groupbit) != 0, or
// all of them if mask is null (group all: the mask need not be read).
struct LocalParcels {
  int n;            // local atoms
  const int *mask;  // null: every atom is a parcel
  int groupbit;
  const double *x;  // positions, 3 per atom (LIGGGHTS' atom->x[0]: the rows are contiguous)

  bool in_group(int i) const { return !mask || (mask[i] & groupbit); }
  const double *position(int i) const { return x + 3 * std::size_t(i); }
};

class CellMap {
 public:
  virtual ~CellMap() = default;

  // Lays the cells on the box and processor grid of this pass.
  virtual void update(const Decomposition &dec) = 0;

  // Whether a cell can hold a parcel at x: the position is finite and, for
  // a grid, within one box length of the box.
  virtual bool holds(const double *x) const = 0;

  // slot[i] of every local atom: its cell's slot, -1 for atoms outside the
  // group or outside every cell (CFD cells: outside the mesh, or not yet
  // exchanged). Activates the slots. Returns -1, or the index of a parcel
  // no cell holds (then the slots are incomplete).
  virtual int bin(const LocalParcels &parcels, int *slot) = 0;

  // The slot of a cell this rank owns, activated: where the partial sums
  // other ranks send for it go (CellExchange::plan).
  virtual int owned_slot(CellId cell) = 0;

  // End of a pass: the slots are released (the caller has zeroed their
  // sums before); the map may lay its slots out anew.
  virtual void end_pass() = 0;

  // Slots the per-slot arrays must hold.
  virtual std::size_t nslots() const = 0;
  // Changes when the slots are laid out anew: per-slot data then start from
  // zero. Between changes, slots are only added after the existing ones.
  unsigned layout() const { return layout_; }

  // Values per slot the map adds to the cell sums, completed across ranks
  // with them, and from which inv_volume() takes the cell volume.
  virtual int nvalues() const { return 0; }
  // Adds this rank's values of every active slot into sums[slot * stride +
  // offset + k], k < nvalues(); called once per pass, after bin().
  virtual void add_values(double * /*sums*/, int /*stride*/, int /*offset*/) const {}
  // 1 / V of a slot's cell, from its completed sums: the number of parcels
  // in the cell and the map's values.
  virtual double inv_volume(double parcels, const double *values) const = 0;

  // The regular grid the cells are, or null. Grid cells are laid on the box,
  // which must then stay as it is, and can be written as per-cell files.
  virtual const RegularCellGrid *grid() const { return nullptr; }
  bool writes_cell_files() const { return grid() != nullptr; }
  // Slots this rank stores at the least (before any parcel is binned).
  virtual double min_slots() const { return 0.0; }
  // Bytes per slot of the map's own bookkeeping.
  virtual double slot_bytes() const { return sizeof(CellId) + sizeof(int); }
  virtual double memory_usage() const { return memory_usage_base(); }

  // Slots holding parcels (or, after the exchange's plan, owned cells
  // other ranks have parcels in) this pass, in the order they were activated.
  const std::vector<int> &active() const { return active_; }
  // The parcel that activated each active slot, in active() order: the
  // slot's first parcel (lowest index) in bin(); -1 for owned_slot().
  const std::vector<int> &first_parcels() const { return first_; }
  CellId cell(int slot) const { return cell_[slot]; }
  int owner(int slot) const { return owner_[slot]; }

  // Whether a cell's owner is the lowest rank with parcels in it, found and
  // set by the exchange (SharedCellExchange::plan; CFD cells), rather than
  // fixed by the cell (grid cells: the rank of its sub-domain).
  virtual bool owner_follows_parcels() const { return false; }
  void set_owner(int slot, int rank) { owner_[slot] = rank; }

  double memory_usage_base() const;

 protected:
  std::vector<int> active_, first_;
  std::vector<CellId> cell_;   // global cell id per slot (valid while active)
  std::vector<int> owner_;     // owner rank per slot (valid while active)
  unsigned layout_ = 0;
};

// Cells of a regular grid (cell_grid.h). Its slots are those of a window:
// a box of cells this rank stores densely, which holds the rank's owned
// cells and every local parcel's cell, and is rebuilt when it does not.
// The cell id and owner of every window slot are kept from one pass to the
// next (laid out with the window, owners again when the decomposition
// changes), and a slot is active in the pass its stamp holds: activating a
// slot takes no work per cell, and the binning loop no branch that the
// first parcel of every cell would mispredict.
class GridCellMap final : public CellMap {
 public:
  static constexpr int kWindowMargin = 2;     // cells around the parcels' bounding box in a new window
  static constexpr int kWindowFitEvery = 50;  // passes between comparisons of the window with its use

  GridCellMap(int nx, int ny, int nz) : grid_(nx, ny, nz) {}

  void update(const Decomposition &dec) override;
  bool holds(const double *x) const override
  {
    int ijk[3];
    return grid_.locate(x, ijk);
  }
  int bin(const LocalParcels &parcels, int *slot) override;
  int owned_slot(CellId cell) override;
  void end_pass() override;
  std::size_t nslots() const override { return std::size_t(window_.nslots()); }
  double inv_volume(double, const double *) const override { return inv_volume_; }
  const RegularCellGrid *grid() const override { return &grid_; }
  double min_slots() const override;
  // id, owner and stamp of every window slot; active and first parcel per active slot
  double slot_bytes() const override { return sizeof(CellId) + 2 * sizeof(int) + 2 * sizeof(unsigned); }
  double memory_usage() const override;

  const CellWindow &window() const { return window_; }

 private:
  RegularCellGrid grid_;
  CellWindow window_;
  std::vector<unsigned> stamp_;  // per window slot: the last pass it was active in
  unsigned pass_ = 1;            // this pass's stamp (0: never active)
  double inv_volume_ = 1.0;      // 1 / cell volume of the last update
  int passes_since_fit_ = 0;     // passes since the window size was last compared with its use

  bool owned_cells(int lo[3], int hi[3]) const;
  int bin_window(const LocalParcels &parcels, int *slot);
  template <bool ALL> int scan_window(const LocalParcels &parcels, int *slot);
  void lay_window(const int lo[3], const int hi[3]);
  void set_owners();
  bool fit_window();
};

// Cells of the CFD mesh: each parcel's cell id and that cell's volume, as
// fix cfd/coupling received them at its last exchange (columns of its
// per-atom array). Every parcel of a cell carries the same volume, so the
// cell volume is the sum of its parcels' volumes over their number. A cell's
// owner is the lowest rank with parcels in it in the pass: this rank until
// SharedCellExchange::plan sets it (on one rank, this rank).
class CoupledCellMap final : public CellMap {
 public:
  // rows() returns the per-atom array at the time of a pass (it moves as
  // atoms are added); rows()[i][id_column] is atom i's cell id (< 0:
  // outside the mesh), rows()[i][volume_column] the cell's volume.
  CoupledCellMap(std::function<double **()> rows, int id_column, int volume_column, int me);

  void update(const Decomposition &) override {}
  bool holds(const double *x) const override;
  int bin(const LocalParcels &parcels, int *slot) override;
  int owned_slot(CellId cell) override { return slot_of(cell, -1); }
  void end_pass() override;
  std::size_t nslots() const override { return cell_.size(); }
  int nvalues() const override { return 1; }
  void add_values(double *sums, int stride, int offset) const override;
  double inv_volume(double parcels, const double *values) const override { return parcels / values[0]; }
  bool owner_follows_parcels() const override { return true; }
  double slot_bytes() const override { return sizeof(CellId) + sizeof(int) + sizeof(double); }
  double memory_usage() const override;

 private:
  std::function<double **()> rows_;
  int id_column_, volume_column_, me_;
  std::unordered_map<CellId, int> slot_of_cell_;  // slot of each CFD cell this pass
  std::vector<double> volume_;   // per slot: sum of the cell volume over this rank's parcels

  int slot_of(CellId cell, int parcel);  // parcel: the one that activates a new slot, or -1
};

}  // namespace BGK

#endif
