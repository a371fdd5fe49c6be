/* ----------------------------------------------------------------------
   Costs of the cell exchange of fix bgk/collision on this machine, for the
   scaling model of validation/speed-accuracy.md (run by
   validation/benchmarks/cell_exchange_cost.py under mpirun -np 2):

     message   one message of N cells' sums between two ranks (ping-pong,
               one way), N = 1 ... 65536 cells of `values` doubles
     pack      gathering `values` doubles of a cell from strided per-slot
               sums into a message and adding them back (the loops of
               SharedCellExchange::complete), per cell, on one rank
     exchange  SharedCellExchange on CoupledCellMap cells, both ranks with
               parcels in the same C cells, steady state: plan() and the
               two complete() calls of a pass (13 and 2 values)
     local     the same with C cells of one rank only: plan() per active cell
     moving    every cell changes its rank set every pass: plan() with the
               rendezvous of every cell

   Wall times, the least over repeated calls or passes (the slowest rank's).
   Prints one JSON object per line on rank 0.
------------------------------------------------------------------------- */

#include "cell_exchange.h"
#include "cell_map.h"

#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <random>
#include <string>
#include <vector>

using namespace BGK;

namespace {

int me, nprocs;

// Seconds of one call of f: the least over calls repeated for about
// `budget` seconds (at least `min_reps` times), timed one by one, so that
// other load on the machine (which only adds time) is left out as far as
// possible. The same count on every rank.
template <class F> double time_per_call(F &&f, double budget = 0.2, int min_reps = 10)
{
  const double t0 = MPI_Wtime();
  f();
  double first = MPI_Wtime() - t0;
  MPI_Allreduce(MPI_IN_PLACE, &first, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  const int reps = std::max(min_reps, first > 0 ? int(budget / first) : min_reps);
  double best = 1e30;
  for (int r = 0; r < reps; r++) {
    const double t1 = MPI_Wtime();
    f();
    best = std::min(best, MPI_Wtime() - t1);
  }
  MPI_Allreduce(MPI_IN_PLACE, &best, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  return best;
}

void message_costs(int values)
{
  for (int n = 1; n <= 65536; n *= 4) {
    std::vector<double> buf(std::size_t(n) * values, 1.0);
    const int count = n * values;
    const double round_trip = time_per_call([&] {  // rank 0's round trip: its least is the one that counts
      if (me == 0) {
        MPI_Send(buf.data(), count, MPI_DOUBLE, 1, 7, MPI_COMM_WORLD);
        MPI_Recv(buf.data(), count, MPI_DOUBLE, 1, 7, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      } else if (me == 1) {
        MPI_Recv(buf.data(), count, MPI_DOUBLE, 0, 7, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        MPI_Send(buf.data(), count, MPI_DOUBLE, 0, 7, MPI_COMM_WORLD);
      }
    });
    if (me == 0)
      std::printf("{\"kind\": \"message\", \"cells\": %d, \"values\": %d, \"bytes\": %d, \"seconds\": %.6e}\n", n,
                  values, count * 8, round_trip / 2);
  }
}

// Per-slot sums of `stride` doubles; `cells` slots in random order among
// 2 cells' worth of slots, as active slots are in a pass.
void pack_costs(int values, int stride)
{
  std::mt19937 rng(12345);
  for (int n = 1000; n <= 1000000; n *= 10) {
    std::vector<double> sums(std::size_t(2 * n) * stride, 1.0), buf(std::size_t(n) * values);
    std::vector<int> slots(2 * n);
    std::iota(slots.begin(), slots.end(), 0);
    std::shuffle(slots.begin(), slots.end(), rng);
    slots.resize(n);
    const std::size_t nv = values;
    const double seconds = time_per_call(
        [&] {
          for (std::size_t m = 0; m < std::size_t(n); m++)
            for (std::size_t v = 0; v < nv; v++) buf[m * nv + v] = sums[std::size_t(slots[m]) * stride + v];
          for (std::size_t m = 0; m < std::size_t(n); m++)
            for (std::size_t v = 0; v < nv; v++) sums[std::size_t(slots[m]) * stride + v] += buf[m * nv + v];
        },
        0.1, 3);
    if (me == 0)
      std::printf("{\"kind\": \"pack\", \"cells\": %d, \"values\": %d, \"stride\": %d, \"seconds_per_cell\": %.6e}\n",
                  n, values, stride, seconds / n);
  }
}

// rows of fix cfd/coupling: column 1 the cell id, column 2 its volume
struct Rows {
  std::vector<double> data;
  std::vector<double *> rows;
  void set(const std::vector<CellId> &ids)
  {
    data.assign(ids.size() * 3, 1.0);
    rows.resize(ids.size());
    for (std::size_t i = 0; i < ids.size(); i++) {
      data[3 * i + 1] = double(ids[i]);
      rows[i] = &data[3 * i];
    }
  }
};

// kind: "exchange" (the same cells on both ranks), "local" (distinct
// cells), "moving" (distinct cells, a new set every pass).
void pass_costs(const char *kind)
{
  const std::string k = kind;
  const int stride_sums = 13, stride_fluct = 11, nsums = 13, ftotals = 2;
  for (int n = 100; n <= 100000; n *= 10) {
    Rows cfd;
    CoupledCellMap cells([&cfd] { return cfd.rows.data(); }, 1, 2, me);
    SharedCellExchange exchange(MPI_COMM_WORLD);
    std::vector<CellId> ids[2];
    for (int set = 0; set < 2; set++)
      for (int c = 0; c < n; c++) {
        const CellId shared = CellId(7) * c + set * 7 * CellId(n);
        ids[set].push_back(k == "exchange" ? shared : shared * nprocs + me);
      }
    std::shuffle(ids[1].begin(), ids[1].end(), std::mt19937(me + 1));
    std::vector<int> mask(n, 1), slot(n);
    std::vector<double> x(3 * size_t(n), 0.0);  // all at the origin
    std::vector<double> sums, fluct;
    int pass = 0;
    double t_plan = 1e30, t_complete = 1e30;  // least over the passes after the first
    const double per_pass = time_per_call(
        [&] {
          cfd.set(ids[k == "moving" ? pass % 2 : 0]);
          pass++;
          cells.bin({n, mask.data(), 1, x.data()}, slot.data());
          sums.assign(cells.nslots() * stride_sums, 1.0);
          fluct.assign(cells.nslots() * stride_fluct, 1.0);
          const double t0 = MPI_Wtime();
          exchange.plan(cells);
          const double t1 = MPI_Wtime();
          exchange.complete(sums.data(), stride_sums, nsums);
          exchange.complete(fluct.data(), stride_fluct, ftotals);
          const double t2 = MPI_Wtime();
          if (pass > 2) {
            t_plan = std::min(t_plan, t1 - t0);
            t_complete = std::min(t_complete, t2 - t1);
          }
          cells.end_pass();
        },
        1.0, 12);
    double times[2] = {t_plan, t_complete};
    MPI_Allreduce(MPI_IN_PLACE, times, 2, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
    if (me == 0)
      std::printf("{\"kind\": \"%s\", \"cells\": %d, \"shared_cells\": %d, \"peers\": %d, \"values\": %d, "
                  "\"pass_seconds\": %.6e, \"plan_seconds\": %.6e, \"complete_seconds\": %.6e}\n",
                  kind, n, k == "exchange" ? n : 0, exchange.peers(), nsums + ftotals, per_pass, times[0],
                  times[1]);
    std::fflush(stdout);
  }
}

}  // namespace

int main(int argc, char **argv)
{
  MPI_Init(&argc, &argv);
  MPI_Comm_rank(MPI_COMM_WORLD, &me);
  MPI_Comm_size(MPI_COMM_WORLD, &nprocs);
  const int values = argc > 1 ? std::atoi(argv[1]) : 13;
  if (nprocs < 2) {
    if (me == 0) std::fprintf(stderr, "bgk-cell-exchange-bench: run on 2 ranks (mpirun -np 2)\n");
    MPI_Finalize();
    return 2;
  }
  message_costs(values);
  pack_costs(values, 13);
  for (const char *kind : {"exchange", "local", "moving"}) pass_costs(kind);
  std::fflush(stdout);
  MPI_Finalize();
  return 0;
}
