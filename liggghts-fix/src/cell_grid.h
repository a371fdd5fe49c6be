/* ----------------------------------------------------------------------
   A regular grid of collision cells over the simulation box.

   The grid is global and fixed: cell (i,j,k) depends only on the box and on
   nx, ny, nz, never on the number of MPI ranks. Each cell is owned by the
   rank whose sub-domain contains the cell centre; owners combine the partial
   sums of all ranks (see cell_exchange.h). The fix holds it in a
   GridCellMap (cell_map.h).
------------------------------------------------------------------------- */

#ifndef BGK_CELL_GRID_H
#define BGK_CELL_GRID_H

#include <cmath>
#include <cstdint>
#include <vector>

namespace BGK {

using CellId = int64_t;

// The box and the processor grid cells are laid on: LIGGGHTS' Domain and
// Comm as plain values (not owned), so that the cell code needs neither.
struct Decomposition {
  double boxlo[3] = {0, 0, 0};
  double prd[3] = {1, 1, 1};        // box lengths (Domain::prd)
  bool periodic[3] = {false, false, false};
  int procgrid[3] = {1, 1, 1};      // processors along each direction
  int myloc[3] = {0, 0, 0};         // this rank's position in the processor grid
  const double *split[3] = {nullptr, nullptr, nullptr};  // procgrid[d] + 1 sub-domain bounds as box fractions (Comm::xsplit)
  int ***grid2proc = nullptr;       // rank at each processor-grid position (Comm::grid2proc)
};

class RegularCellGrid {
 public:
  RegularCellGrid(int nx, int ny, int nz);

  // Re-reads box bounds, periodicity and the processor decomposition; true
  // if a cell's owner may have changed (the first call, or another
  // decomposition).
  bool update(const Decomposition &d);

  // Cell indices of position x. Periodic directions wrap (atoms may sit
  // slightly outside the box between re-neighborings), others clamp.
  // False (ijk unset) for a position that is not finite or lies more than
  // one box length outside the box: no cell holds it.
  bool locate(const double *x, int ijk[3]) const
  {
    for (int d = 0; d < 3; d++) {
      const double f = (x[d] - lo_[d]) * inv_h_[d];
      const int i = (f >= 0.0 && f < n_real_[d]) ? static_cast<int>(f) : outside_floor(f, d);
      if (i < 0) return false;
      ijk[d] = i;
    }
    return true;
  }

  CellId id(const int ijk[3]) const { return ijk[0] + n_[0] * (CellId(ijk[1]) + CellId(n_[1]) * ijk[2]); }
  void indices(CellId id, int ijk[3]) const;
  int owner(const int ijk[3]) const;
  // Inclusive range of cell indices along dim d owned by this rank (hi < lo if none).
  int owned_lo(int d) const { return owned_lo_[d]; }
  int owned_hi(int d) const { return owned_hi_[d]; }

  int n(int d) const { return n_[d]; }
  CellId ncells() const { return CellId(n_[0]) * n_[1] * n_[2]; }
  double cell_volume() const { return h_[0] * h_[1] * h_[2]; }
  double origin(int d) const { return lo_[d]; }
  double spacing(int d) const { return h_[d]; }
  double inv_spacing(int d) const { return inv_h_[d]; }

  int outside(int i, int d) const;  // wrap or clamp an index outside [0, n)
  // Cell index along d for f = (x - lo) / h outside [0, n), out of line:
  // for parcels outside the box. -1 if f is not finite or more than one box
  // length outside (|f| < 2n then also keeps the conversion to int defined).
  [[gnu::cold]] int outside_floor(double f, int d) const;

 private:
  int n_[3];
  double n_real_[3];                 // n_ as doubles (range test before the conversion to int)
  double lo_[3] = {0, 0, 0}, h_[3] = {1, 1, 1}, inv_h_[3] = {1, 1, 1};
  bool periodic_[3] = {false, false, false};
  std::vector<int> proc_coord_[3];   // processor-grid coordinate owning each cell index
  int owned_lo_[3] = {0, 0, 0}, owned_hi_[3] = {-1, -1, -1};
  int ***grid2proc_ = nullptr;       // LIGGGHTS' processor map (not owned)
  std::vector<int> ranks_;           // its ranks at the last update, by processor-grid position
  bool updated_ = false;             // update() has run
};

// A box of cells [lo, hi] (inclusive) that this rank stores densely.
class CellWindow {
 public:
  bool contains(const int ijk[3]) const
  {
    return ijk[0] >= lo[0] && ijk[0] <= hi[0] && ijk[1] >= lo[1] && ijk[1] <= hi[1] && ijk[2] >= lo[2] &&
        ijk[2] <= hi[2];
  }
  int slot(const int ijk[3]) const
  {
    return (ijk[0] - lo[0]) + size[0] * ((ijk[1] - lo[1]) + size[1] * (ijk[2] - lo[2]));
  }
  void set(const int new_lo[3], const int new_hi[3])
  {
    for (int d = 0; d < 3; d++) {
      lo[d] = new_lo[d];
      hi[d] = new_hi[d];
      size[d] = hi[d] - lo[d] + 1;
    }
  }
  long nslots() const { return long(size[0]) * size[1] * size[2]; }
  // cell indices of a slot (the inverse of slot())
  void indices(int slot, int ijk[3]) const
  {
    ijk[0] = lo[0] + slot % size[0];
    slot /= size[0];
    ijk[1] = lo[1] + slot % size[1];
    ijk[2] = lo[2] + slot / size[1];
  }

  int lo[3] = {0, 0, 0}, hi[3] = {-1, -1, -1}, size[3] = {0, 0, 0};
};

// Window slot of a position: RegularCellGrid::locate, CellWindow::contains
// and CellWindow::slot in one step. It copies the parameters of both, so a
// per-parcel loop holding it as a local keeps them in registers (members
// reached through a pointer are reloaded after stores the compiler cannot
// prove unrelated, such as those into the slots it binds).
class SlotLocator {
 public:
  SlotLocator(const RegularCellGrid &grid, const CellWindow &window) : grid_(&grid), window_(&window)
  {
    for (int d = 0; d < 3; d++) {
      lo_[d] = grid.origin(d);
      inv_h_[d] = grid.inv_spacing(d);
      window_lo_[d] = window.lo[d];
      half_size_[d] = 0.5 * window.size[d];
      window_size_[d] = window.size[d];
    }
  }

  // Slot of the cell containing x, or -1 if that cell is outside the window
  // or no cell holds x (RegularCellGrid::locate then says which).
  int slot(const double *x) const
  {
    const int s = inner_slot(x);
    return s >= 0 ? s : exact_slot(*grid_, *window_, x);
  }

  // slot() for positions inside the window, away from its lower faces; -1
  // for all others, which exact_slot places. g = f - lo_w with f = (x - lo)
  // / h in grid cells is exact for f >= lo_w (both are multiples of
  // ulp(f)), so int(g) = floor(f) - lo_w. The one test |g - s/2| < s/2
  // holds only for 0 < g < s (not for NaN), as the rounding of g - s/2
  // cannot cross +-s/2.
  int inner_slot(const double *x) const
  {
    int slot = 0;
    for (int d = 2; d >= 0; d--) {
      const double g = (x[d] - lo_[d]) * inv_h_[d] - window_lo_[d];
      if (!(std::fabs(g - half_size_[d]) < half_size_[d])) return -1;
      slot = slot * window_size_[d] + static_cast<int>(g);
    }
    return slot;
  }

  // slot() with the full test of every direction, out of line.
  [[gnu::cold]] static int exact_slot(const RegularCellGrid &grid, const CellWindow &window, const double *x);

 private:
  const RegularCellGrid *grid_;
  const CellWindow *window_;
  double lo_[3], inv_h_[3];
  double window_lo_[3], half_size_[3];  // window.lo and window.size / 2 as doubles
  int window_size_[3];
};

}  // namespace BGK

#endif
