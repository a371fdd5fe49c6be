/* ----------------------------------------------------------------------
   Completes per-cell sums across MPI ranks without global arrays.

   Each rank accumulates partial sums for the cells its atoms are in, one
   slot per cell (cell_map.h). A cell's owner (CellMap::owner) receives the
   partial sums of every other rank that has atoms in the cell, adds them to
   its own, and returns the totals to those ranks. Traffic is proportional
   to the number of cells shared across sub-domain boundaries, not to the
   total number of cells.
------------------------------------------------------------------------- */

#ifndef BGK_CELL_EXCHANGE_H
#define BGK_CELL_EXCHANGE_H

#include "cell_map.h"

#include <mpi.h>
#include <vector>

namespace BGK {

class CellExchange {
 public:
  explicit CellExchange(MPI_Comm world);

  // Builds the communication pattern for this step from the active slots
  // of `cells` (the local slots holding partial sums), their cell ids and
  // owner ranks. The cells other ranks send sums for are activated on their
  // owner (CellMap::owned_slot), which may add slots: size the per-slot
  // arrays after this call.
  void plan(CellMap &cells);

  // Replaces the partial sums (nvalues per slot, stride `stride`) of every
  // planned slot by the total over all ranks.
  void complete(double *sums, int stride, int nvalues);

  // Doubles sent plus received by this rank in the complete() calls since
  // reset_traffic(), and cells it sent to owners in the last plan().
  double traffic() const { return traffic_; }
  void reset_traffic() { traffic_ = 0.0; }
  int shared_cells() const { return int(send_slots_.size()); }

 private:
  MPI_Comm world_;
  int nprocs_, me_;
  // cells this rank sends to owners, grouped by destination rank
  std::vector<int> send_slots_, send_counts_, send_displs_;
  // cells this rank owns and receives contributions for, grouped by source
  std::vector<int> recv_slots_, recv_counts_, recv_displs_;
  std::vector<double> send_buf_, recv_buf_;
  std::vector<CellId> send_ids_, recv_ids_;  // cell ids of the plan (kept: no per-step allocation)
  std::vector<int> fill_;
  std::vector<int> counts_scaled_a_, displs_scaled_a_, counts_scaled_b_, displs_scaled_b_;
  double traffic_ = 0.0;
};

}  // namespace BGK

#endif
