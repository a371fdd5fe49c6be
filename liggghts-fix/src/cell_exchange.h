/* ----------------------------------------------------------------------
   Completes per-cell sums across MPI ranks without global arrays.

   Each rank accumulates partial sums for the cells its atoms are in, one
   slot per cell (cell_map.h). A cell's owner (CellMap::owner) receives the
   partial sums of every other rank that has atoms in the cell, adds them to
   its own in rank order, and returns the totals to those ranks. Traffic is
   proportional to the number of cells shared across sub-domain boundaries,
   not to the total number of cells.

     OwnerCellExchange   the owner is fixed by the cell (GridCellMap: the
                         rank whose sub-domain holds the cell's centre). The
                         plan finds the senders of each owner with an
                         all-to-all of counts and cell ids.
     SharedCellExchange  the owner is the lowest rank with parcels in the
                         cell (CoupledCellMap, CellMap::owner_follows_parcels).
                         A rendezvous keeps, for every cell, the ranks with
                         parcels in it: each rank tells the cell's directory
                         rank (id mod nprocs) when it starts or stops having
                         parcels in a cell, and the directory tells the
                         cell's ranks their new list. Both go as sparse
                         messages (non-blocking consensus, NBX: Hoefler,
                         Siebert & Lumsdaine, PPoPP 2010), so a pass in
                         which no parcel changes its cell's rank set sends
                         nothing but one empty non-blocking barrier per
                         round. The sums then go point to point between
                         ranks that share cells, in an order both sides
                         know (cell id), without ids on the wire.
------------------------------------------------------------------------- */

#ifndef BGK_CELL_EXCHANGE_H
#define BGK_CELL_EXCHANGE_H

#include "cell_map.h"

#include <mpi.h>

#include <cstdint>
#include <map>
#include <unordered_map>
#include <utility>
#include <vector>

namespace BGK {

class CellExchange {
 public:
  virtual ~CellExchange() = default;

  // Builds the communication pattern for this pass from the active slots
  // of `cells` (the local slots holding partial sums) and their cell ids;
  // sets or reads their owners. Cells other ranks send sums for may be
  // activated on their owner (CellMap::owned_slot), which may add slots:
  // size the per-slot arrays after this call.
  virtual void plan(CellMap &cells) = 0;

  // Replaces the partial sums (nvalues per slot, stride `stride`) of every
  // planned slot by the total over all ranks.
  virtual void complete(double *sums, int stride, int nvalues) = 0;

  // Doubles sent plus received by this rank in the complete() calls since
  // reset_traffic(), and cells it sent to owners in the last plan().
  double traffic() const { return traffic_; }
  void reset_traffic() { traffic_ = 0.0; }
  virtual int shared_cells() const = 0;
  // Ranks this rank sends sums to or receives sums from (last plan).
  virtual int peers() const = 0;
  virtual double memory_usage() const = 0;

 protected:
  double traffic_ = 0.0;
};

// Owners fixed by the cell; plan() with MPI_Alltoall(v) over all ranks.
class OwnerCellExchange : public CellExchange {
 public:
  explicit OwnerCellExchange(MPI_Comm world);

  void plan(CellMap &cells) override;
  void complete(double *sums, int stride, int nvalues) override;
  int shared_cells() const override { return int(send_slots_.size()); }
  int peers() const override;
  double memory_usage() const override;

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
};

// Owners by locality (the lowest rank with parcels in the cell); sparse,
// point-to-point messages between the ranks that share cells.
class SharedCellExchange : public CellExchange {
 public:
  explicit SharedCellExchange(MPI_Comm world);
  ~SharedCellExchange() override;
  SharedCellExchange(const SharedCellExchange &) = delete;
  SharedCellExchange &operator=(const SharedCellExchange &) = delete;

  void plan(CellMap &cells) override;
  void complete(double *sums, int stride, int nvalues) override;
  int shared_cells() const override { return int(send_slots_.size()); }
  int peers() const override { return int(peer_rank_.size()); }
  double memory_usage() const override;

  // The ranks with parcels in a cell this rank had parcels in at the last
  // plan(), ascending (this rank among them); empty for other cells.
  std::vector<int> sharers(CellId cell) const;
  // The peer ranks of the last plan, ascending.
  const std::vector<int> &peer_ranks() const { return peer_rank_; }
  // Rendezvous messages this rank sent in the last plan (to directories
  // and, as a directory, to the cells' ranks).
  int rendezvous_messages() const { return rendezvous_messages_; }

 private:
  using Message = std::pair<int, std::vector<CellId>>;  // source rank, payload

  // One round between the peers: from each peer p, into[into_off[p] * nvalues ...] is received, and
  // from[from_off[p] * nvalues ...] is sent to it (the blocks given by consecutive offsets); waits for both.
  void swap_blocks(double *into, const std::vector<int> &into_off, const double *from,
                   const std::vector<int> &from_off, int nvalues, int tag);

  struct Known {
    CellId cell = -1;        // -1: an empty entry of the table
    unsigned pass = 0;       // the last plan() in which this rank had parcels in it
    int owner = -1;          // the lowest rank with parcels in the cell (-1: not yet told)
    std::vector<int> ranks;  // ranks with parcels in the cell, ascending; empty when only this rank has
  };

  // The cells of this rank's last plans by id: open addressing with linear
  // probing, so that a lookup reads one entry, not a node per cell, and
  // cells of neighbouring ids sit in neighbouring entries. Entries are
  // removed by backward shift, and stay where they are until the next
  // erase() or reserve().
  class KnownCells {
   public:
    std::size_t size() const { return size_; }
    std::size_t capacity() const { return entries_.size(); }
    // room for `more` insertions without moving entries (grows, or shrinks a
    // table far larger than needed)
    void reserve(std::size_t more);
    // the entry of a cell, inserted (empty ranks) if absent; true if inserted
    std::pair<Known *, bool> insert(CellId cell);
    const Known *find(CellId cell) const;
    Known *find(CellId cell) { return const_cast<Known *>(static_cast<const KnownCells &>(*this).find(cell)); }
    void erase(CellId cell);
    std::vector<Known> &entries() { return entries_; }
    const std::vector<Known> &entries() const { return entries_; }

   private:
    std::vector<Known> entries_;
    std::size_t size_ = 0;
    // the id with its high bits folded in: the cells of a sub-domain, runs
    // of consecutive CFD cell ids visited about in id order, stay in
    // neighbouring entries
    std::size_t home(CellId cell) const
    {
      const std::uint64_t id = std::uint64_t(cell);
      return std::size_t(id ^ (id >> 21) ^ (id >> 42)) & (entries_.size() - 1);
    }
  };

  MPI_Comm comm_;  // a duplicate of the world: its tags are the exchange's own
  int nprocs_, me_;
  unsigned pass_ = 0;
  KnownCells known_;                                        // cells of this rank's last plans
  std::vector<CellId> left_;                                // cells it stopped having parcels in at the last plan
  std::unordered_map<CellId, std::vector<int>> directory_;  // cells with id % nprocs == me: their ranks
  std::map<int, std::vector<CellId>> out_;                  // rendezvous messages by destination
  std::vector<Message> in_;
  std::vector<CellId> changed_;
  std::vector<Known *> slot_known_;  // per active slot (in active() order): its entry in known_
  int rendezvous_messages_ = 0;

  // per peer (ascending rank): [send_off_[p], send_off_[p + 1]) in
  // send_slots_ (cells this rank sends to the peer, their owner) and
  // [recv_off_[p], recv_off_[p + 1]) in recv_slots_ (cells this rank owns
  // and the peer has parcels in), each ordered by cell id
  std::vector<int> peer_rank_, send_off_, recv_off_, send_slots_, recv_slots_;
  std::vector<std::pair<int, std::pair<CellId, int>>> send_plan_, recv_plan_;  // (peer, (cell, slot))
  std::vector<double> send_buf_, recv_buf_;
  std::vector<MPI_Request> requests_;

  void sparse_exchange(int tag);
};

}  // namespace BGK

#endif
