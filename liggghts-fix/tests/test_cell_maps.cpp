/* ----------------------------------------------------------------------
   Unit tests of the cell maps (src/cell_map.h) and the cell exchange
   (src/cell_exchange.h), without LIGGGHTS. Run under mpirun on 1, 2 and 4
   ranks (tests/test_bgk_cell_maps.py): the map tests lay out processor
   grids of their own on every rank, the exchange tests use the real ranks.
------------------------------------------------------------------------- */

#include "cell_exchange.h"
#include "cell_map.h"

#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <vector>

using namespace BGK;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// A box and a processor grid over it as LIGGGHTS' Domain and Comm describe
// them: sub-domain bounds as box fractions, ranks in the order of
// MPI_Cart_create ((i * py + j) * pz + k).
class Layout {
 public:
  Layout(const double lo[3], const double hi[3], bool periodic, const int procs[3])
  {
    for (int d = 0; d < 3; d++) {
      lo_[d] = lo[d];
      hi_[d] = hi[d];
      procs_[d] = procs[d];
      periodic_ = periodic;
      for (int p = 0; p <= procs[d]; p++) split_[d].push_back(double(p) / procs[d]);
    }
    ranks_.resize(size_t(procs[0]) * procs[1] * procs[2]);
    for (size_t r = 0; r < ranks_.size(); r++) ranks_[r] = int(r);
    rows_.resize(size_t(procs[0]) * procs[1]);
    for (size_t r = 0; r < rows_.size(); r++) rows_[r] = &ranks_[r * procs[2]];
    planes_.resize(procs[0]);
    for (int i = 0; i < procs[0]; i++) planes_[i] = &rows_[size_t(i) * procs[1]];
  }
  Layout(const Layout &) = delete;

  // sub-domain bounds along d, as fractions of the box (procs[d] + 1 values)
  void set_split(int d, std::vector<double> split) { split_[d] = std::move(split); }

  int nranks() const { return int(ranks_.size()); }

  // The decomposition as the given rank sees it.
  Decomposition seen_by(int rank) const
  {
    Decomposition dec;
    const int loc[3] = {rank / (procs_[1] * procs_[2]), rank / procs_[2] % procs_[1], rank % procs_[2]};
    for (int d = 0; d < 3; d++) {
      dec.boxlo[d] = lo_[d];
      dec.prd[d] = hi_[d] - lo_[d];
      dec.periodic[d] = periodic_;
      dec.procgrid[d] = procs_[d];
      dec.myloc[d] = loc[d];
      dec.split[d] = split_[d].data();
    }
    dec.grid2proc = const_cast<int ***>(planes_.data());
    return dec;
  }

 private:
  double lo_[3], hi_[3];
  int procs_[3];
  bool periodic_ = false;
  std::vector<double> split_[3];
  std::vector<int> ranks_;
  std::vector<int *> rows_;
  std::vector<int **> planes_;
};

// Positions and a group mask, viewed as LocalParcels (positions contiguous,
// 3 per parcel, as LIGGGHTS stores them).
struct Parcels {
  std::vector<std::vector<double>> x;
  std::vector<int> mask;
  std::vector<double> flat;

  void add(double px, double py, double pz, bool in_group = true)
  {
    x.push_back({px, py, pz});
    mask.push_back(in_group ? 1 : 2);
  }
  LocalParcels view()
  {
    flat.clear();
    for (const auto &p : x) flat.insert(flat.end(), p.begin(), p.end());
    return {int(x.size()), mask.data(), 1, flat.data()};
  }
};

// Bins all parcels; -1 or the index of a parcel no cell holds.
int bin(CellMap &cells, Parcels &parcels, std::vector<int> &slot)
{
  slot.assign(parcels.x.size(), -7);
  return cells.bin(parcels.view(), slot.data());
}

CellId grid_id(const int n[3], int i, int j, int k)
{
  return i + CellId(n[0]) * (j + CellId(n[1]) * k);
}

int world_rank()
{
  int me;
  MPI_Comm_rank(MPI_COMM_WORLD, &me);
  return me;
}

int world_size()
{
  int n;
  MPI_Comm_size(MPI_COMM_WORLD, &n);
  return n;
}

}  // namespace

/* ----------------------------------------------------------------------
   GridCellMap
------------------------------------------------------------------------- */

// Box [0, 1] x [0, 2] x [-1, 1], grid 4 x 2 x 2: cells 0.25 x 1 x 1.
class GridCells : public ::testing::Test {
 protected:
  static constexpr double lo[3] = {0.0, 0.0, -1.0}, hi[3] = {1.0, 2.0, 1.0};
  static constexpr int n[3] = {4, 2, 2}, one[3] = {1, 1, 1};
};

TEST_F(GridCells, SlotCellOwnerAndVolumeOfKnownPositions)
{
  Layout layout(lo, hi, false, one);
  GridCellMap cells(n[0], n[1], n[2]);
  cells.update(layout.seen_by(0));

  Parcels p;
  p.add(0.1, 0.5, -0.5);                       // (0, 0, 0)
  p.add(0.3, 1.5, 0.5);                        // (1, 1, 1)
  p.add(0.25, 0.0, -1.0);                      // on the lower faces of (1, 0, 0)
  p.add(0.0, 0.0, -1.0);                       // the box's lower corner: (0, 0, 0)
  p.add(1.0, 2.0, 1.0);                        // the upper corner, in the last cell: (3, 1, 1)
  p.add(0.75, 1.0, 0.0);                       // on the lower faces of (3, 1, 1)
  p.add(std::nextafter(0.75, 0.0), 1.0, 0.0);  // just below them: (2, 1, 1)
  p.add(-0.1, 0.5, 0.0);                       // outside, non-periodic: clamped to (0, 0, 1)
  p.add(1.9, -1.5, -1.9);                      // less than a box length outside: (3, 0, 0)
  p.add(0.6, 0.6, 0.6, false);                 // not in the group
  const CellId expected[] = {grid_id(n, 0, 0, 0), grid_id(n, 1, 1, 1), grid_id(n, 1, 0, 0), grid_id(n, 0, 0, 0),
                             grid_id(n, 3, 1, 1), grid_id(n, 3, 1, 1), grid_id(n, 2, 1, 1), grid_id(n, 0, 0, 1),
                             grid_id(n, 3, 0, 0), -1};

  std::vector<int> slot;
  EXPECT_EQ(bin(cells, p, slot), -1);
  for (size_t i = 0; i < p.x.size(); i++) {
    if (expected[i] < 0) {
      EXPECT_EQ(slot[i], -1) << "parcel " << i;
      continue;
    }
    ASSERT_GE(slot[i], 0) << "parcel " << i;
    ASSERT_LT(size_t(slot[i]), cells.nslots());
    EXPECT_EQ(cells.cell(slot[i]), expected[i]) << "parcel " << i;
    EXPECT_EQ(cells.owner(slot[i]), 0) << "parcel " << i;
    EXPECT_TRUE(cells.holds(p.x[i].data()));
  }
  // one slot per cell, active once, in the order the parcels reached them
  EXPECT_EQ(slot[0], slot[3]);
  EXPECT_EQ(slot[4], slot[5]);
  const std::vector<CellId> order = {grid_id(n, 0, 0, 0), grid_id(n, 1, 1, 1), grid_id(n, 1, 0, 0), grid_id(n, 3, 1, 1),
                                     grid_id(n, 2, 1, 1), grid_id(n, 0, 0, 1), grid_id(n, 3, 0, 0)};
  ASSERT_EQ(cells.active().size(), order.size());
  for (size_t k = 0; k < order.size(); k++) EXPECT_EQ(cells.cell(cells.active()[k]), order[k]);

  EXPECT_EQ(cells.inv_volume(3.0, nullptr), 1.0 / (0.25 * 1.0 * 1.0));
  EXPECT_EQ(cells.nvalues(), 0);
  ASSERT_NE(cells.grid(), nullptr);
  EXPECT_EQ(cells.grid()->ncells(), 16);
}

TEST_F(GridCells, PeriodicPositionsWrap)
{
  Layout layout(lo, hi, true, one);
  GridCellMap cells(n[0], n[1], n[2]);
  cells.update(layout.seen_by(0));
  Parcels p;
  p.add(1.0, 2.0, 1.0);     // the upper faces are the lower ones: (0, 0, 0)
  p.add(-0.1, -0.5, -1.5);  // below: (3, 1, 1)
  p.add(1.9, 3.5, 2.9);     // almost a box length above: (3, 1, 1)
  std::vector<int> slot;
  EXPECT_EQ(bin(cells, p, slot), -1);
  EXPECT_EQ(cells.cell(slot[0]), grid_id(n, 0, 0, 0));
  EXPECT_EQ(cells.cell(slot[1]), grid_id(n, 3, 1, 1));
  EXPECT_EQ(cells.cell(slot[2]), grid_id(n, 3, 1, 1));
}

TEST_F(GridCells, NoCellHoldsFarOrNonFinitePositions)
{
  for (const bool periodic : {false, true}) {
    Layout layout(lo, hi, periodic, one);
    GridCellMap cells(n[0], n[1], n[2]);
    cells.update(layout.seen_by(0));
    const double bad[][3] = {{2.01, 0.5, 0.0}, {0.5, -2.01, 0.0}, {0.5, 0.5, 3.01}, {kNaN, 0.5, 0.0},
                             {0.5, kInf, 0.0}, {0.5, 0.5, -kInf}};
    for (const auto &x : bad) {
      EXPECT_FALSE(cells.holds(x)) << x[0] << " " << x[1] << " " << x[2] << (periodic ? " periodic" : "");
      Parcels p;
      p.add(0.1, 0.1, 0.1);
      p.add(x[0], x[1], x[2]);
      std::vector<int> slot;
      EXPECT_EQ(bin(cells, p, slot), 1);  // the index of the parcel no cell holds
    }
    // outside the group, it is not binned at all
    Parcels p;
    p.add(kNaN, 0.5, 0.0, false);
    std::vector<int> slot;
    EXPECT_EQ(bin(cells, p, slot), -1);
    EXPECT_EQ(slot[0], -1);
  }
}

// Grid 3 x 4 x 1 over the unit cube, processor grid 2 x 2 x 1: a cell
// belongs to the sub-domain holding its centre; a centre on a sub-domain
// bound (x = 0.5) belongs to the upper one.
TEST(GridCellOwners, OwnerHoldsTheCellCentre)
{
  const double lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  const int procs[3] = {2, 2, 1}, n[3] = {3, 4, 1};
  for (const bool uneven : {false, true}) {
    Layout layout(lo, hi, true, procs);
    if (uneven) layout.set_split(0, {0.0, 0.6, 1.0});  // x centres 1/6 and 1/2 below 0.6
    const int px_of_i[2][3] = {{0, 1, 1}, {0, 0, 1}};
    const int py_of_j[4] = {0, 0, 1, 1};
    for (int me = 0; me < layout.nranks(); me++) {
      GridCellMap cells(n[0], n[1], n[2]);
      cells.update(layout.seen_by(me));
      Parcels p;
      std::vector<CellId> ids;
      std::vector<int> owners;
      for (int j = 0; j < n[1]; j++)
        for (int i = 0; i < n[0]; i++) {
          p.add((i + 0.5) / n[0], (j + 0.5) / n[1], 0.5);
          ids.push_back(grid_id(n, i, j, 0));
          owners.push_back(px_of_i[uneven][i] * procs[1] + py_of_j[j]);
        }
      std::vector<int> slot;
      EXPECT_EQ(bin(cells, p, slot), -1);
      int owned = 0;
      for (size_t c = 0; c < ids.size(); c++) {
        EXPECT_EQ(cells.cell(slot[c]), ids[c]);
        EXPECT_EQ(cells.owner(slot[c]), owners[c]) << "cell " << ids[c] << " seen by rank " << me;
        owned += owners[c] == me;
      }
      // the cells it owns, stored at the least, with the window's margin (all of a 3 x 4 grid)
      EXPECT_EQ(cells.min_slots(), owned > 0 ? 12.0 : 1.0) << "rank " << me;
    }
  }
}

// The window of a rank that owns few cells follows its parcels, and is
// refitted to the cells in use every kWindowFitEvery passes.
TEST(GridCellWindow, FollowsTheParcelsAndIsRefitted)
{
  const double lo[3] = {0, 0, 0}, hi[3] = {20, 1, 1};
  const int procs[3] = {4, 1, 1}, n[3] = {20, 1, 1};
  Layout layout(lo, hi, false, procs);
  GridCellMap cells(n[0], n[1], n[2]);
  cells.update(layout.seen_by(0));  // owns cells 0-4
  EXPECT_EQ(cells.min_slots(), 5.0 + 2 * GridCellMap::kWindowMargin);

  Parcels near;
  near.add(1.5, 0.5, 0.5);
  std::vector<int> slot;
  EXPECT_EQ(bin(cells, near, slot), -1);
  EXPECT_EQ(cells.nslots(), 7u);  // cells 0-4 and the margin
  EXPECT_EQ(cells.cell(slot[0]), 1);
  const unsigned first = cells.layout();
  cells.end_pass();

  Parcels far = near;
  far.add(15.5, 0.5, 0.5);  // a parcel far from the owned cells: the window grows
  EXPECT_EQ(bin(cells, far, slot), -1);
  EXPECT_NE(cells.layout(), first);
  EXPECT_EQ(cells.nslots(), 18u);  // cells 0-17
  EXPECT_EQ(cells.cell(slot[1]), 15);
  EXPECT_EQ(cells.owner(slot[1]), 3);
  const unsigned grown = cells.layout();
  cells.end_pass();

  // back near the owned cells: the large window stays until the refit, at
  // the kWindowFitEvery-th pass since it was laid out
  for (int pass = 2; pass < GridCellMap::kWindowFitEvery; pass++) {
    EXPECT_EQ(bin(cells, near, slot), -1);
    EXPECT_EQ(cells.cell(slot[0]), 1);
    cells.end_pass();
  }
  EXPECT_EQ(cells.layout(), grown);
  EXPECT_EQ(cells.nslots(), 18u);
  EXPECT_EQ(bin(cells, near, slot), -1);
  cells.end_pass();  // the refit
  EXPECT_NE(cells.layout(), grown);
  EXPECT_EQ(cells.nslots(), 7u);
  EXPECT_TRUE(cells.active().empty());
  EXPECT_EQ(bin(cells, near, slot), -1);
  EXPECT_EQ(cells.cell(slot[0]), 1);

  // an owned cell without parcels gets its slot when another rank sends sums for it
  const int s = cells.owned_slot(4);
  EXPECT_EQ(cells.cell(s), 4);
  EXPECT_EQ(cells.owner(s), 0);
  EXPECT_EQ(cells.active().size(), 2u);
  EXPECT_EQ(cells.owned_slot(4), s);  // once
  EXPECT_EQ(cells.active().size(), 2u);
}

// Each active slot's first parcel (lowest index), over passes and a new
// window; owned slots activated without parcels have none.
TEST_F(GridCells, FirstParcelOfEveryActiveSlot)
{
  Layout layout(lo, hi, false, one);
  GridCellMap cells(n[0], n[1], n[2]);
  cells.update(layout.seen_by(0));
  Parcels p;
  p.add(0.6, 0.5, 0.5, false);  // not in the group
  p.add(0.1, 0.5, -0.5);        // (0, 0, 0)
  p.add(0.9, 1.5, 0.5);         // (3, 1, 1)
  p.add(0.2, 0.2, -0.2);        // (0, 0, 0) again
  p.add(0.9, 1.1, 0.1);         // (3, 1, 1) again
  p.add(0.4, 0.5, -0.5);        // (1, 0, 0)
  std::vector<int> slot;
  for (int pass = 0; pass < 3; pass++) {
    EXPECT_EQ(bin(cells, p, slot), -1);
    const std::vector<int> expected = {1, 2, 5};
    ASSERT_EQ(cells.active().size(), expected.size()) << "pass " << pass;
    ASSERT_EQ(cells.first_parcels().size(), expected.size());
    for (size_t k = 0; k < expected.size(); k++) {
      EXPECT_EQ(cells.first_parcels()[k], expected[k]) << "pass " << pass;
      EXPECT_EQ(cells.active()[k], slot[expected[k]]);
    }
    if (pass == 2) {
      const int s = cells.owned_slot(grid_id(n, 2, 1, 1));
      EXPECT_EQ(cells.active().back(), s);
      EXPECT_EQ(cells.first_parcels().back(), -1);
    }
    cells.end_pass();
    EXPECT_TRUE(cells.active().empty() && cells.first_parcels().empty());
  }
}

// SlotLocator::slot equals RegularCellGrid::locate, CellWindow::contains and
// CellWindow::slot for positions on, next to and between the faces of the
// cells, the window and the box, outside the box and not finite.
TEST(GridSlotLocator, EqualsLocateAndWindow)
{
  const double lo[3] = {-0.3, 0.0, 1e-3}, hi[3] = {0.7, 3.0, 1e-3 + 7e-4};
  const int n[3] = {10, 6, 7};
  for (const bool periodic : {false, true}) {
    Decomposition dec;
    double split[2] = {0.0, 1.0};
    int rank = 0, *row = &rank, **plane = &row;
    for (int d = 0; d < 3; d++) {
      dec.boxlo[d] = lo[d];
      dec.prd[d] = hi[d] - lo[d];
      dec.periodic[d] = periodic;
      dec.split[d] = split;
    }
    dec.grid2proc = &plane;
    RegularCellGrid grid(n[0], n[1], n[2]);
    grid.update(dec);
    for (const auto &w : {std::vector<int>{0, 0, 0, 9, 5, 6}, std::vector<int>{2, 1, 3, 6, 4, 3}}) {
      CellWindow window;
      window.set(&w[0], &w[3]);
      const SlotLocator locator(grid, window);
      // per direction: every cell face (and its neighbours in floating
      // point), the middle of every cell, the box faces a box length out
      std::vector<double> coords[3];
      for (int d = 0; d < 3; d++) {
        const double h = grid.spacing(d);
        for (int i = -n[d] - 1; i <= 2 * n[d] + 1; i++) {
          const double face = lo[d] + i * h;
          for (const double x : {face, std::nextafter(face, -kInf), std::nextafter(face, kInf), face + 0.5 * h})
            coords[d].push_back(x);
        }
        coords[d].insert(coords[d].end(), {kNaN, kInf, -kInf, lo[d] - 1e300});
      }
      long inside = 0, fast = 0;
      for (const double x : coords[0])
        for (const double y : coords[1])
          for (const double z : coords[2]) {
            const double pos[3] = {x, y, z};
            int ijk[3];
            const int expected = grid.locate(pos, ijk) && window.contains(ijk) ? window.slot(ijk) : -1;
            ASSERT_EQ(locator.slot(pos), expected) << x << " " << y << " " << z << (periodic ? " periodic" : "");
            const int inner = locator.inner_slot(pos);
            ASSERT_TRUE(inner == -1 || inner == expected) << x << " " << y << " " << z;
            inside += expected >= 0;
            fast += inner >= 0;
          }
      EXPECT_GT(fast, 0);  // both paths tested: the one test and exact_slot
      EXPECT_GT(inside, fast);
    }
  }
}

// Owners follow a new decomposition of the same grid (and window): the map
// sets them again when the processor bounds or ranks change.
TEST(GridCellOwners, FollowANewDecomposition)
{
  const double lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  const int procs[3] = {2, 1, 1}, n[3] = {4, 1, 1};
  Layout layout(lo, hi, false, procs);
  GridCellMap cells(n[0], n[1], n[2]);
  Parcels p;
  for (int i = 0; i < n[0]; i++) p.add((i + 0.5) / n[0], 0.5, 0.5);
  std::vector<int> slot;
  auto owners = [&] {
    EXPECT_EQ(bin(cells, p, slot), -1);
    std::vector<int> o;
    for (int i = 0; i < n[0]; i++) o.push_back(cells.owner(slot[i]));
    cells.end_pass();
    return o;
  };
  cells.update(layout.seen_by(0));
  EXPECT_EQ(owners(), (std::vector<int>{0, 0, 1, 1}));
  const unsigned laid = cells.layout();
  layout.set_split(0, {0.0, 0.3, 1.0});  // cell centres 0.125 below, 0.375 above the new bound
  cells.update(layout.seen_by(0));
  EXPECT_EQ(owners(), (std::vector<int>{0, 1, 1, 1}));
  layout.set_split(0, {0.0, 0.8, 1.0});
  cells.update(layout.seen_by(0));
  EXPECT_EQ(owners(), (std::vector<int>{0, 0, 0, 1}));
  EXPECT_EQ(cells.layout(), laid);  // the same window throughout: only the owners changed
}

/* ----------------------------------------------------------------------
   CoupledCellMap
------------------------------------------------------------------------- */

// Per-atom rows as fix cfd/coupling holds them: cell id in column 1,
// cell volume in column 2.
struct CfdRows {
  std::vector<std::vector<double>> values;
  std::vector<double *> rows;

  void add(double id, double volume) { values.push_back({0.0, id, volume}); }
  double **get()
  {
    rows.clear();
    for (auto &r : values) rows.push_back(r.data());
    return rows.data();
  }
};

TEST(CoupledCells, CellsOwnersAndVolumesFromTheCfdColumns)
{
  CfdRows cfd;
  const int me = 2;  // the rank the map is on: every cell's owner until an exchange finds another
  CoupledCellMap cells([&cfd] { return cfd.get(); }, 1, 2, me);
  EXPECT_TRUE(cells.owner_follows_parcels());
  const CellId big = CellId(1) << 40;
  Parcels p;
  const struct {
    double id, volume;
    bool in_group;
    int cell_order;  // order of the cell's first parcel, -1 = no slot
  } parcels[] = {{7, 0.1, true, 0},          {3, 2.5, true, 1},      {7, 0.1, true, 0},    {-1, 0.0, true, -1},
                 {double(big), 1e-9, true, 2}, {kNaN, 1.0, true, -1}, {12, 3.0, false, -1}, {7, 0.1, true, 0}};
  for (const auto &q : parcels) {
    cfd.add(q.id, q.volume);
    p.add(0.0, 0.0, 0.0, q.in_group);  // the CFD side placed them: positions play no part
  }
  std::vector<int> slot;
  EXPECT_EQ(bin(cells, p, slot), -1);
  ASSERT_EQ(cells.active().size(), 3u);
  ASSERT_EQ(cells.nslots(), 3u);
  for (size_t i = 0; i < p.x.size(); i++) {
    EXPECT_EQ(slot[i], parcels[i].cell_order) << "parcel " << i;  // slots in the order the cells came
    if (slot[i] < 0) continue;
    EXPECT_EQ(cells.cell(slot[i]), CellId(parcels[i].id));
    EXPECT_EQ(cells.owner(slot[i]), me);
  }

  // the volume sums, added to the cell sums at the map's offset
  ASSERT_EQ(cells.nvalues(), 1);
  const int stride = 3, offset = 1;
  std::vector<double> sums(cells.nslots() * stride, 0.0);
  cells.add_values(sums.data(), stride, offset);
  EXPECT_EQ(sums[0 * stride + offset], 0.1 + 0.1 + 0.1);
  EXPECT_EQ(sums[1 * stride + offset], 2.5);
  EXPECT_EQ(sums[2 * stride + offset], 1e-9);
  EXPECT_EQ(sums[0 * stride], 0.0);  // nothing else written
  EXPECT_EQ(sums[0 * stride + 2], 0.0);
  EXPECT_EQ(cells.inv_volume(3.0, &sums[offset]), 3.0 / (0.1 + 0.1 + 0.1));
  EXPECT_DOUBLE_EQ(cells.inv_volume(3.0, &sums[offset]), 10.0);
  EXPECT_EQ(cells.inv_volume(1.0, &sums[stride + offset]), 1.0 / 2.5);

  EXPECT_TRUE(cells.holds(p.x[0].data()));
  const double nan_x[3] = {kNaN, 0, 0}, inf_x[3] = {0, 0, kInf};
  EXPECT_FALSE(cells.holds(nan_x));
  EXPECT_FALSE(cells.holds(inf_x));
  EXPECT_EQ(cells.grid(), nullptr);

  // the next pass numbers its cells from 0 again, from the rows of that pass
  const unsigned layout = cells.layout();
  cells.end_pass();
  EXPECT_TRUE(cells.active().empty());
  CfdRows moved;
  moved.add(3, 2.5);
  moved.add(5, 1.0);
  cfd = moved;
  Parcels q;
  q.add(0, 0, 0);
  q.add(0, 0, 0);
  EXPECT_EQ(bin(cells, q, slot), -1);
  EXPECT_EQ(slot[0], 0);
  EXPECT_EQ(slot[1], 1);
  EXPECT_EQ(cells.cell(0), 3);
  EXPECT_EQ(cells.cell(1), 5);
  EXPECT_EQ(cells.owner(1), me);
  cells.set_owner(1, 0);
  EXPECT_EQ(cells.owner(1), 0);
  EXPECT_EQ(cells.layout(), layout);  // slots are only added: per-slot data stay
  EXPECT_EQ(cells.nslots(), 3u);
  std::fill(sums.begin(), sums.end(), 0.0);
  cells.add_values(sums.data(), stride, offset);
  EXPECT_EQ(sums[offset], 2.5);  // the volume of the pass before was released
  EXPECT_EQ(sums[2 * stride + offset], 0.0);

  // a cell this rank owns, without parcels: a new slot after the others
  const int s = cells.owned_slot(8);
  EXPECT_EQ(s, 2);
  EXPECT_EQ(cells.cell(s), 8);
  EXPECT_EQ(cells.owned_slot(3), 0);
  EXPECT_EQ(cells.active().size(), 3u);
}

/* ----------------------------------------------------------------------
   CellExchange on the ranks of MPI_COMM_WORLD
------------------------------------------------------------------------- */

namespace {

// Cell c has parcels on rank r when (c + r) % 3 != 0; on one rank, cells
// with c % 3 == 0 have none.
bool has_parcels(CellId c, int rank) { return (c + rank) % 3 != 0; }

// Sums per slot: [0] ranks with parcels in the cell, [1] sum of (rank + 1)
// over them, [2] the cell id times [0], [3] a value the exchange must leave
// alone (stride 4, 3 values exchanged).
constexpr int kStride = 4, kExchanged = 3;
constexpr double kUntouched = -7.0;

void fill_sums(const CellMap &cells, std::vector<double> &sums, int me)
{
  for (int s : cells.active()) {
    double *row = &sums[size_t(s) * kStride];
    row[0] = 1.0;
    row[1] = me + 1.0;
    row[2] = double(cells.cell(s));
    row[3] = kUntouched;
  }
}

// The sizing the fix does after bin() and plan(): zeros for new slots.
void size_sums(const CellMap &cells, std::vector<double> &sums)
{
  if (sums.size() < cells.nslots() * kStride) sums.resize(cells.nslots() * kStride, 0.0);
}

// Every active slot of this rank holds its cell's totals over all ranks,
// and every cell with parcels anywhere is active on its owner.
void expect_totals(const CellMap &cells, const std::vector<double> &sums, CellId ncells,
                   const std::function<int(CellId)> &owner_of)
{
  const int me = world_rank(), nprocs = world_size();
  std::map<CellId, int> slot_of;
  for (int s : cells.active()) {
    EXPECT_TRUE(slot_of.emplace(cells.cell(s), s).second) << "cell " << cells.cell(s) << " active twice";
  }
  for (CellId c = 0; c < ncells; c++) {
    double ranks = 0.0, rank_sum = 0.0;
    for (int r = 0; r < nprocs; r++)
      if (has_parcels(c, r)) {
        ranks += 1.0;
        rank_sum += r + 1.0;
      }
    const auto found = slot_of.find(c);
    const bool mine = has_parcels(c, me), owned = owner_of(c) == me;
    if (!(mine || (owned && ranks > 0))) {
      EXPECT_TRUE(found == slot_of.end()) << "cell " << c << " active on rank " << me << " without parcels";
      continue;
    }
    if (found == slot_of.end()) {
      ADD_FAILURE() << "cell " << c << " (owner " << owner_of(c) << ") not active on rank " << me;
      continue;
    }
    const double *row = &sums[size_t(found->second) * kStride];
    EXPECT_EQ(cells.owner(found->second), owner_of(c));
    EXPECT_EQ(row[0], ranks) << "cell " << c << " on rank " << me;
    EXPECT_EQ(row[1], rank_sum) << "cell " << c << " on rank " << me;
    EXPECT_EQ(row[2], double(c) * ranks) << "cell " << c << " on rank " << me;
    EXPECT_EQ(row[3], mine ? kUntouched : 0.0) << "cell " << c << " on rank " << me;
  }
}

}  // namespace

TEST(CellExchange, DeliversEveryGridCellsSumsToItsOwner)
{
  const int me = world_rank(), nprocs = world_size();
  int procs[3] = {0, 0, 0};
  MPI_Dims_create(nprocs, 3, procs);
  const double lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  const int n[3] = {5, 4, 3};
  Layout layout(lo, hi, true, procs);
  GridCellMap cells(n[0], n[1], n[2]);
  cells.update(layout.seen_by(me));

  // a parcel of this rank in each of its cells, in random order of cells
  Parcels p;
  const CellId ncells = CellId(n[0]) * n[1] * n[2];
  for (CellId c = ncells - 1; c >= 0; c--) {
    if (!has_parcels((c * 7) % ncells, me)) continue;
    const CellId id = (c * 7) % ncells;
    const int i = int(id % n[0]), j = int(id / n[0] % n[1]), k = int(id / (n[0] * n[1]));
    p.add((i + 0.3) / n[0], (j + 0.6) / n[1], (k + 0.9) / n[2]);
  }
  std::vector<int> slot;
  EXPECT_EQ(bin(cells, p, slot), -1);
  std::vector<double> sums;
  size_sums(cells, sums);
  fill_sums(cells, sums, me);

  EXPECT_FALSE(cells.owner_follows_parcels());
  OwnerCellExchange exchange(MPI_COMM_WORLD);
  exchange.plan(cells);
  size_sums(cells, sums);
  exchange.complete(sums.data(), kStride, kExchanged);

  expect_totals(cells, sums, ncells, [&cells, n](CellId c) {
    const int ijk[3] = {int(c % n[0]), int(c / n[0] % n[1]), int(c / (n[0] * n[1]))};
    return cells.grid()->owner(ijk);
  });
  int shared = 0;
  for (int s : cells.active()) shared += cells.owner(s) != me && has_parcels(cells.cell(s), me);
  EXPECT_EQ(exchange.shared_cells(), shared);
  if (nprocs > 1) {
    EXPECT_GT(shared, 0) << "rank " << me << " shares no cells: the test would not exchange anything";
  }
}

TEST(CellExchange, DeliversEveryCfdCellsSumsToItsOwner)
{
  const int me = world_rank(), nprocs = world_size();
  // sparse, large CFD cell ids; two parcels per cell, the cell's volume 1 + c
  const CellId ncells = 30, spacing = 1000003;
  CfdRows cfd;
  Parcels p;
  for (CellId c = 0; c < ncells; c++) {
    if (!has_parcels(c, me)) continue;
    for (int twice = 0; twice < 2; twice++) {
      cfd.add(double(c * spacing), 1.0 + c);
      p.add(0, 0, 0);
    }
  }
  CoupledCellMap cells([&cfd] { return cfd.get(); }, 1, 2, me);
  std::vector<int> slot;
  EXPECT_EQ(bin(cells, p, slot), -1);

  const int slot_count = int(cells.nslots());
  // the fix's layout: its sums (parcels, rank + 1, cell id), the map's
  // volume sum, then a value that is not exchanged
  const int stride = 5, offset = 3, exchanged = 4;
  std::vector<double> sums(cells.nslots() * stride, 0.0);
  for (int s : cells.active()) {
    double *row = &sums[size_t(s) * stride];
    row[0] = 2.0;
    row[1] = me + 1.0;
    row[2] = double(cells.cell(s));
    row[4] = kUntouched;
  }
  cells.add_values(sums.data(), stride, offset);

  SharedCellExchange exchange(MPI_COMM_WORLD);
  exchange.plan(cells);
  EXPECT_EQ(cells.nslots(), size_t(slot_count)) << "the owner of a cell has parcels in it: no slot added";
  if (sums.size() < cells.nslots() * stride) sums.resize(cells.nslots() * stride, 0.0);
  exchange.complete(sums.data(), stride, exchanged);

  std::map<CellId, int> slot_of;
  for (int s : cells.active()) slot_of[cells.cell(s)] = s;
  for (CellId c = 0; c < ncells; c++) {
    const CellId id = c * spacing;
    int ranks = 0, lowest = -1;
    double rank_sum = 0.0;
    for (int r = 0; r < nprocs; r++)
      if (has_parcels(c, r)) {
        ranks++;
        rank_sum += r + 1.0;
        if (lowest < 0) lowest = r;
      }
    const bool expect_active = has_parcels(c, me);
    const auto found = slot_of.find(id);
    EXPECT_EQ(found != slot_of.end(), expect_active) << "cell " << id << " on rank " << me;
    if (found == slot_of.end()) continue;
    const double *row = &sums[size_t(found->second) * stride];
    EXPECT_EQ(cells.owner(found->second), lowest) << "cell " << id << " on rank " << me;
    EXPECT_EQ(row[0], 2.0 * ranks) << "cell " << id << " on rank " << me;
    EXPECT_EQ(row[1], rank_sum) << "cell " << id << " on rank " << me;
    EXPECT_EQ(row[2], double(id) * ranks) << "cell " << id << " on rank " << me;
    EXPECT_EQ(row[offset], 2.0 * ranks * (1.0 + c)) << "cell " << id << " on rank " << me;
    EXPECT_EQ(cells.inv_volume(row[0], &row[offset]), 1.0 / (1.0 + c)) << "cell " << id << " on rank " << me;
    EXPECT_EQ(row[4], has_parcels(c, me) ? kUntouched : 0.0) << "cell " << id << " on rank " << me;
  }
  if (nprocs > 1) {
    // rank 0, the lowest, owns every cell it shares and sends none
    EXPECT_GT(exchange.peers(), 0) << "rank " << me << " shares no cells";
  }
}

namespace {

// A ring of ranks: rank r has parcels in its cells 10 r .. 10 r + 9 and in
// some of the next rank's (which, depends on the pass); in pass 2 it leaves
// its cell 10 r + 9, which no other rank has parcels in.
bool ring_has(CellId c, int rank, int nprocs, int pass)
{
  const int home = int(c / 10), k = int(c % 10);
  if (home == rank) return !(pass == 2 && k == 9);
  if (nprocs > 1 && home == (rank + 1) % nprocs) return pass < 2 ? k < 3 : (k >= 1 && k < 3) || k == 5;
  return false;
}

}  // namespace

TEST(SharedCellExchange, OwnersByLocalityAndSumsOnlyBetweenSharingRanks)
{
  const int me = world_rank(), nprocs = world_size();
  const CellId ncells = 10 * CellId(nprocs);
  CfdRows cfd;
  CoupledCellMap cells([&cfd] { return cfd.get(); }, 1, 2, me);
  SharedCellExchange exchange(MPI_COMM_WORLD);
  std::vector<double> sums;
  for (int pass = 0; pass < 3; pass++) {
    cfd = CfdRows();
    Parcels p;
    for (CellId c = ncells - 1; c >= 0; c--)
      if (ring_has(c, me, nprocs, pass)) {
        cfd.add(double(c), 1.0);
        p.add(0, 0, 0);
      }
    std::vector<int> slot;
    EXPECT_EQ(bin(cells, p, slot), -1);
    const size_t nslots = cells.nslots();
    sums.assign(nslots * kStride, 0.0);
    fill_sums(cells, sums, me);
    exchange.plan(cells);
    EXPECT_EQ(cells.nslots(), nslots) << "pass " << pass;
    exchange.complete(sums.data(), kStride, kExchanged);

    std::set<int> expected_peers;
    int sent = 0;
    for (int s : cells.active()) {
      const CellId c = cells.cell(s);
      std::vector<int> ranks;
      double rank_sum = 0.0;
      for (int r = 0; r < nprocs; r++)
        if (ring_has(c, r, nprocs, pass)) {
          ranks.push_back(r);
          rank_sum += r + 1.0;
        }
      const double *row = &sums[size_t(s) * kStride];
      EXPECT_EQ(cells.owner(s), ranks.front()) << "cell " << c << " on rank " << me << ", pass " << pass;
      EXPECT_EQ(row[0], double(ranks.size())) << "cell " << c << " on rank " << me << ", pass " << pass;
      EXPECT_EQ(row[1], rank_sum) << "cell " << c << " on rank " << me << ", pass " << pass;
      EXPECT_EQ(row[2], double(c) * double(ranks.size())) << "cell " << c << " on rank " << me;
      EXPECT_EQ(row[3], kUntouched);
      EXPECT_EQ(exchange.sharers(c), ranks) << "cell " << c << " on rank " << me << ", pass " << pass;
      if (ranks.size() > 1) {
        if (ranks.front() != me) {
          expected_peers.insert(ranks.front());
          sent++;
        } else {
          for (int r : ranks)
            if (r != me) expected_peers.insert(r);
        }
      }
    }
    // only the ring neighbours that share cells with this rank
    EXPECT_EQ(exchange.peer_ranks(), std::vector<int>(expected_peers.begin(), expected_peers.end()))
        << "rank " << me << ", pass " << pass;
    EXPECT_EQ(exchange.peers(), int(expected_peers.size()));
    EXPECT_LE(exchange.peers(), 2);
    EXPECT_EQ(exchange.shared_cells(), sent);
    int messages = exchange.rendezvous_messages(), all_messages = 0;
    MPI_Allreduce(&messages, &all_messages, 1, MPI_INT, MPI_SUM, MPI_COMM_WORLD);
    if (pass == 1) {
      EXPECT_EQ(messages, 0) << "no parcel changed its cell's ranks: no rendezvous message";
    } else if (pass == 2 && nprocs > 2) {
      EXPECT_GT(all_messages, 0);
    }
    if (pass == 2) {  // cells this rank left are forgotten
      EXPECT_TRUE(exchange.sharers(10 * CellId(me) + 9).empty());
      if (nprocs > 1) {
        EXPECT_TRUE(exchange.sharers(10 * CellId((me + 1) % nprocs)).empty());
      }
    }
    EXPECT_GT(exchange.memory_usage(), 0.0);
    cells.end_pass();
  }
}

namespace {

// Whether rank r has parcels in cell c in a pass: a hash of the three, so
// that every rank knows every other rank's cells; about 2 in 5 cells.
bool random_has(CellId c, int rank, int pass)
{
  std::uint64_t h = std::uint64_t(c) * 0x9E3779B97F4A7C15ull ^ std::uint64_t(rank + 1) * 0xC2B2AE3D27D4EB4Full ^
      std::uint64_t(pass + 1) * 0x165667B19E3779F9ull;
  h ^= h >> 29;
  h *= 0xBF58476D1CE4E5B9ull;
  h ^= h >> 32;
  return h % 5 < 2;
}

}  // namespace

// Many cells joining and leaving over passes (the table of known cells
// grows, shrinks and removes entries), sparse ids: every pass's totals and
// owners are those of the cells' ranks.
TEST(SharedCellExchange, CellsJoiningAndLeavingOverManyPasses)
{
  const int me = world_rank(), nprocs = world_size();
  const CellId ncells = 3000, spacing = 7919;
  CfdRows cfd;
  CoupledCellMap cells([&cfd] { return cfd.get(); }, 1, 2, me);
  SharedCellExchange exchange(MPI_COMM_WORLD);
  std::vector<double> sums;
  for (int pass = 0; pass < 8; pass++) {
    // pass 5: few cells (the table shrinks), then many again
    const CellId n = pass == 5 ? 40 : ncells;
    cfd = CfdRows();
    Parcels p;
    for (CellId c = 0; c < n; c++)
      if (random_has(c, me, pass)) {
        cfd.add(double(c * spacing), 1.0);
        p.add(0, 0, 0);
      }
    std::vector<int> slot;
    EXPECT_EQ(bin(cells, p, slot), -1);
    sums.assign(cells.nslots() * kStride, 0.0);
    fill_sums(cells, sums, me);
    exchange.plan(cells);
    exchange.complete(sums.data(), kStride, kExchanged);
    int wrong = 0;
    for (int s : cells.active()) {
      const CellId c = cells.cell(s) / spacing;
      int lowest = -1;
      double ranks = 0.0, rank_sum = 0.0;
      for (int r = 0; r < nprocs; r++)
        if (random_has(c, r, pass)) {
          if (lowest < 0) lowest = r;
          ranks += 1.0;
          rank_sum += r + 1.0;
        }
      const double *row = &sums[size_t(s) * kStride];
      wrong += cells.owner(s) != lowest || row[0] != ranks || row[1] != rank_sum ||
          row[2] != double(cells.cell(s)) * ranks || row[3] != kUntouched;
    }
    EXPECT_EQ(wrong, 0) << "cells with wrong totals or owner on rank " << me << ", pass " << pass;
    cells.end_pass();
  }
}

/* ---------------------------------------------------------------------- */

namespace {

// Rank 0 prints GoogleTest's report; the other ranks print their failures.
class RankFailurePrinter : public ::testing::EmptyTestEventListener {
 public:
  explicit RankFailurePrinter(int rank) : rank_(rank) {}
  void OnTestPartResult(const ::testing::TestPartResult &result) override
  {
    if (!result.failed()) return;
    std::printf("[rank %d] %s:%d: Failure\n%s\n", rank_, result.file_name() ? result.file_name() : "?",
                result.line_number(), result.summary());
    std::fflush(stdout);
  }

 private:
  int rank_;
};

}  // namespace

int main(int argc, char **argv)
{
  MPI_Init(&argc, &argv);
  ::testing::InitGoogleTest(&argc, argv);
  const int me = world_rank();
  ::testing::TestEventListeners &listeners = ::testing::UnitTest::GetInstance()->listeners();
  if (me != 0) {
    delete listeners.Release(listeners.default_result_printer());
    listeners.Append(new RankFailurePrinter(me));
  }
  const int failed = RUN_ALL_TESTS() != 0 ? 1 : 0;
  int any_failed = 0;
  MPI_Allreduce(&failed, &any_failed, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  if (me == 0) {
    std::printf("ranks: %d, %s\n", world_size(), any_failed ? "FAILED on some rank" : "passed on every rank");
    std::fflush(stdout);
  }
  MPI_Finalize();
  return any_failed;
}
