#include "cell_exchange.h"

#include <algorithm>
#include <numeric>

using namespace BGK;

/* ----------------------------------------------------------------------
   Owners fixed by the cell
------------------------------------------------------------------------- */

OwnerCellExchange::OwnerCellExchange(MPI_Comm world) : world_(world)
{
  MPI_Comm_size(world_, &nprocs_);
  MPI_Comm_rank(world_, &me_);
  send_counts_.assign(nprocs_, 0);
  send_displs_.assign(nprocs_, 0);
  recv_counts_.assign(nprocs_, 0);
  recv_displs_.assign(nprocs_, 0);
}

void OwnerCellExchange::plan(CellMap &cells)
{
  const std::vector<int> &active = cells.active();
  std::fill(send_counts_.begin(), send_counts_.end(), 0);
  for (int s : active)
    if (cells.owner(s) != me_) send_counts_[cells.owner(s)]++;
  std::exclusive_scan(send_counts_.begin(), send_counts_.end(), send_displs_.begin(), 0);
  const int nsend = send_displs_[nprocs_ - 1] + send_counts_[nprocs_ - 1];

  send_slots_.resize(nsend);
  send_ids_.resize(nsend);
  fill_.assign(send_displs_.begin(), send_displs_.end());
  for (int s : active) {
    const int p = cells.owner(s);
    if (p == me_) continue;
    send_slots_[fill_[p]] = s;
    send_ids_[fill_[p]++] = cells.cell(s);
  }

  MPI_Alltoall(send_counts_.data(), 1, MPI_INT, recv_counts_.data(), 1, MPI_INT, world_);
  std::exclusive_scan(recv_counts_.begin(), recv_counts_.end(), recv_displs_.begin(), 0);
  const int nrecv = recv_displs_[nprocs_ - 1] + recv_counts_[nprocs_ - 1];
  recv_ids_.resize(nrecv);
  MPI_Alltoallv(send_ids_.data(), send_counts_.data(), send_displs_.data(), MPI_INT64_T, recv_ids_.data(),
                recv_counts_.data(), recv_displs_.data(), MPI_INT64_T, world_);

  recv_slots_.resize(nrecv);
  for (int r = 0; r < nrecv; r++) recv_slots_[r] = cells.owned_slot(recv_ids_[r]);
}

void OwnerCellExchange::complete(double *sums, int stride, int nvalues)
{
  if (nprocs_ == 1) return;
  auto scale = [nvalues](const std::vector<int> &in, std::vector<int> &out) {
    out.resize(in.size());
    for (size_t p = 0; p < in.size(); p++) out[p] = in[p] * nvalues;
  };
  scale(send_counts_, counts_scaled_a_);
  scale(send_displs_, displs_scaled_a_);
  scale(recv_counts_, counts_scaled_b_);
  scale(recv_displs_, displs_scaled_b_);

  const size_t nsend = send_slots_.size(), nrecv = recv_slots_.size();
  send_buf_.resize(nsend * nvalues);
  recv_buf_.resize(nrecv * nvalues);

  // partial sums to the owners
  for (size_t m = 0; m < nsend; m++)
    for (int v = 0; v < nvalues; v++) send_buf_[m * nvalues + v] = sums[size_t(send_slots_[m]) * stride + v];
  MPI_Alltoallv(send_buf_.data(), counts_scaled_a_.data(), displs_scaled_a_.data(), MPI_DOUBLE,
                recv_buf_.data(), counts_scaled_b_.data(), displs_scaled_b_.data(), MPI_DOUBLE, world_);
  // owners add them in rank order, so every rank ends with the same totals
  for (size_t m = 0; m < nrecv; m++)
    for (int v = 0; v < nvalues; v++) sums[size_t(recv_slots_[m]) * stride + v] += recv_buf_[m * nvalues + v];

  // totals back to the contributors
  for (size_t m = 0; m < nrecv; m++)
    for (int v = 0; v < nvalues; v++) recv_buf_[m * nvalues + v] = sums[size_t(recv_slots_[m]) * stride + v];
  MPI_Alltoallv(recv_buf_.data(), counts_scaled_b_.data(), displs_scaled_b_.data(), MPI_DOUBLE,
                send_buf_.data(), counts_scaled_a_.data(), displs_scaled_a_.data(), MPI_DOUBLE, world_);
  for (size_t m = 0; m < nsend; m++)
    for (int v = 0; v < nvalues; v++) sums[size_t(send_slots_[m]) * stride + v] = send_buf_[m * nvalues + v];

  traffic_ += 2.0 * double(nsend + nrecv) * nvalues;
}

int OwnerCellExchange::peers() const
{
  int n = 0;
  for (int p = 0; p < nprocs_; p++) n += p != me_ && (send_counts_[p] > 0 || recv_counts_[p] > 0);
  return n;
}

double OwnerCellExchange::memory_usage() const
{
  const std::size_t ints = send_slots_.capacity() + send_counts_.capacity() + send_displs_.capacity() +
      recv_slots_.capacity() + recv_counts_.capacity() + recv_displs_.capacity() + fill_.capacity() +
      counts_scaled_a_.capacity() + displs_scaled_a_.capacity() + counts_scaled_b_.capacity() +
      displs_scaled_b_.capacity();
  return double(ints * sizeof(int) + (send_buf_.capacity() + recv_buf_.capacity()) * sizeof(double) +
                (send_ids_.capacity() + recv_ids_.capacity()) * sizeof(CellId));
}

/* ----------------------------------------------------------------------
   Owners by locality, sparse exchange
------------------------------------------------------------------------- */

namespace {
// tags on the exchange's own communicator
constexpr int kTagDirectory = 1, kTagSharers = 2, kTagPartial = 3, kTagTotal = 4;
}  // namespace

SharedCellExchange::SharedCellExchange(MPI_Comm world)
{
  MPI_Comm_dup(world, &comm_);
  MPI_Comm_size(comm_, &nprocs_);
  MPI_Comm_rank(comm_, &me_);
}

SharedCellExchange::~SharedCellExchange()
{
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Comm_free(&comm_);
}

void SharedCellExchange::KnownCells::reserve(std::size_t more)
{
  const std::size_t need = 2 * (size_ + more);  // at most half full
  std::size_t cap = 16;
  while (cap < need) cap *= 2;
  if (cap <= entries_.size() && 8 * cap > entries_.size()) return;
  std::vector<Known> old;
  old.swap(entries_);
  entries_.resize(cap);
  size_ = 0;
  for (Known &k : old)
    if (k.cell >= 0) *insert(k.cell).first = std::move(k);
}

std::pair<SharedCellExchange::Known *, bool> SharedCellExchange::KnownCells::insert(CellId cell)
{
  const std::size_t mask = entries_.size() - 1;
  for (std::size_t i = home(cell);; i = (i + 1) & mask) {
    Known &e = entries_[i];
    if (e.cell == cell) return {&e, false};
    if (e.cell < 0) {
      e.cell = cell;
      size_++;
      return {&e, true};
    }
  }
}

const SharedCellExchange::Known *SharedCellExchange::KnownCells::find(CellId cell) const
{
  if (entries_.empty()) return nullptr;
  const std::size_t mask = entries_.size() - 1;
  for (std::size_t i = home(cell);; i = (i + 1) & mask) {
    const Known &e = entries_[i];
    if (e.cell == cell) return &e;
    if (e.cell < 0) return nullptr;
  }
}

// Backward shift: the entries after the hole that may fill it move back,
// so that every entry stays reachable from its home without tombstones.
void SharedCellExchange::KnownCells::erase(CellId cell)
{
  Known *found = find(cell);
  if (!found) return;
  const std::size_t mask = entries_.size() - 1;
  std::size_t hole = std::size_t(found - entries_.data());
  for (std::size_t j = (hole + 1) & mask; entries_[j].cell >= 0; j = (j + 1) & mask) {
    const std::size_t h = home(entries_[j].cell);
    // entry j stays if its home lies cyclically in (hole, j]
    const bool stays = hole <= j ? (hole < h && h <= j) : (hole < h || h <= j);
    if (stays) continue;
    entries_[hole] = std::move(entries_[j]);
    hole = j;
  }
  entries_[hole] = Known();
  size_--;
}

std::vector<int> SharedCellExchange::sharers(CellId cell) const
{
  const Known *k = known_.find(cell);
  if (!k || k->pass != pass_ || k->owner < 0) return {};
  return k->ranks.empty() ? std::vector<int>{me_} : k->ranks;
}

// Sends out_[dest] to every dest and receives what other ranks sent this
// rank into in_, ordered by source rank, without knowing the number of
// messages beforehand: synchronous sends, probes until they are all
// received, then a non-blocking barrier whose completion means every rank's
// messages were received (NBX).
void SharedCellExchange::sparse_exchange(int tag)
{
  in_.clear();
  requests_.clear();
  for (auto &m : out_) {
    if (m.second.empty()) continue;
    if (m.first == me_) {
      in_.emplace_back(me_, m.second);
      continue;
    }
    requests_.emplace_back();
    MPI_Issend(m.second.data(), int(m.second.size()), MPI_INT64_T, m.first, tag, comm_, &requests_.back());
  }
  rendezvous_messages_ += int(requests_.size());
  MPI_Request barrier = MPI_REQUEST_NULL;
  bool in_barrier = false;
  int done = 0;
  while (!done) {
    int arrived = 0;
    MPI_Status status;
    MPI_Iprobe(MPI_ANY_SOURCE, tag, comm_, &arrived, &status);
    if (arrived) {
      int n = 0;
      MPI_Get_count(&status, MPI_INT64_T, &n);
      in_.emplace_back(status.MPI_SOURCE, std::vector<CellId>(n));
      MPI_Recv(in_.back().second.data(), n, MPI_INT64_T, status.MPI_SOURCE, tag, comm_, MPI_STATUS_IGNORE);
    }
    if (in_barrier) {
      MPI_Test(&barrier, &done, MPI_STATUS_IGNORE);
    } else {
      int sent = 0;
      MPI_Testall(int(requests_.size()), requests_.data(), &sent, MPI_STATUSES_IGNORE);
      if (sent) {
        MPI_Ibarrier(comm_, &barrier);
        in_barrier = true;
      }
    }
  }
  std::sort(in_.begin(), in_.end(), [](const Message &a, const Message &b) { return a.first < b.first; });
}

void SharedCellExchange::plan(CellMap &cells)
{
  const std::vector<int> &active = cells.active();
  pass_++;
  rendezvous_messages_ = 0;

  // 1. to the directories: the cells this rank starts (id) and stops
  //    (-1 - id) having parcels in
  for (auto &m : out_) m.second.clear();
  // the cells left at the last plan go now: from here to the end of this
  // plan no entry moves, so that slot_known_ stays valid
  for (const CellId c : left_) known_.erase(c);
  left_.clear();
  known_.reserve(active.size());
  slot_known_.resize(active.size());
  for (std::size_t a = 0; a < active.size(); a++) {
    const CellId c = cells.cell(active[a]);
    const auto found = known_.insert(c);
    if (found.second) out_[int(c % nprocs_)].push_back(c);
    found.first->pass = pass_;
    slot_known_[a] = found.first;
  }
  // active cells are distinct: with as many known cells, none was left
  if (known_.size() > active.size()) {
    for (const Known &k : known_.entries()) {
      if (k.cell < 0 || k.pass == pass_) continue;
      out_[int(k.cell % nprocs_)].push_back(-1 - k.cell);
      left_.push_back(k.cell);
    }
  }
  sparse_exchange(kTagDirectory);

  // 2. the directories update their cells' ranks and send the new list
  //    (cell, count, ranks...) to every rank of a changed cell
  changed_.clear();
  for (const Message &m : in_)
    for (const CellId code : m.second) {
      const CellId c = code >= 0 ? code : -1 - code;
      std::vector<int> &ranks = directory_[c];
      const auto at = std::lower_bound(ranks.begin(), ranks.end(), m.first);
      if (code >= 0) {
        if (at == ranks.end() || *at != m.first) ranks.insert(at, m.first);
      } else if (at != ranks.end() && *at == m.first) {
        ranks.erase(at);
      }
      changed_.push_back(c);
    }
  std::sort(changed_.begin(), changed_.end());
  changed_.erase(std::unique(changed_.begin(), changed_.end()), changed_.end());
  for (auto &m : out_) m.second.clear();
  for (const CellId c : changed_) {
    const auto found = directory_.find(c);
    if (found->second.empty()) {
      directory_.erase(found);
      continue;
    }
    const std::vector<int> &ranks = found->second;
    for (const int r : ranks) {
      std::vector<CellId> &out = out_[r];
      out.push_back(c);
      out.push_back(CellId(ranks.size()));
      out.insert(out.end(), ranks.begin(), ranks.end());
    }
  }
  sparse_exchange(kTagSharers);
  for (const Message &m : in_)
    for (std::size_t k = 0; k < m.second.size();) {
      const CellId c = m.second[k];
      const std::size_t n = std::size_t(m.second[k + 1]);
      Known *found = known_.find(c);
      if (found) {
        found->owner = int(m.second[k + 2]);
        if (n > 1)
          found->ranks.assign(m.second.begin() + k + 2, m.second.begin() + k + 2 + n);
        else
          std::vector<int>().swap(found->ranks);  // this rank alone: no storage
      }
      k += 2 + n;
    }

  // 3. owners (the lowest rank with parcels in the cell) and, per peer, the
  //    cells to send and to receive, in cell id order on both sides
  send_plan_.clear();
  recv_plan_.clear();
  for (std::size_t a = 0; a < active.size(); a++) {
    const int s = active[a];
    const CellId c = cells.cell(s);
    const Known &known = *slot_known_[a];
    const int owner = known.owner < 0 ? me_ : known.owner;
    cells.set_owner(s, owner);
    if (known.ranks.empty()) continue;  // this rank alone
    const std::vector<int> &ranks = known.ranks;
    if (owner != me_) {
      send_plan_.push_back({owner, {c, s}});
      continue;
    }
    for (const int r : ranks)
      if (r != me_) recv_plan_.push_back({r, {c, s}});
  }
  std::sort(send_plan_.begin(), send_plan_.end());
  std::sort(recv_plan_.begin(), recv_plan_.end());

  peer_rank_.clear();
  for (const auto &e : send_plan_) peer_rank_.push_back(e.first);
  for (const auto &e : recv_plan_) peer_rank_.push_back(e.first);
  std::sort(peer_rank_.begin(), peer_rank_.end());
  peer_rank_.erase(std::unique(peer_rank_.begin(), peer_rank_.end()), peer_rank_.end());
  const std::size_t npeers = peer_rank_.size();
  send_off_.assign(npeers + 1, 0);
  recv_off_.assign(npeers + 1, 0);
  send_slots_.resize(send_plan_.size());
  recv_slots_.resize(recv_plan_.size());
  std::size_t a = 0, b = 0;
  for (std::size_t p = 0; p < npeers; p++) {
    send_off_[p] = int(a);
    recv_off_[p] = int(b);
    for (; a < send_plan_.size() && send_plan_[a].first == peer_rank_[p]; a++)
      send_slots_[a] = send_plan_[a].second.second;
    for (; b < recv_plan_.size() && recv_plan_[b].first == peer_rank_[p]; b++)
      recv_slots_[b] = recv_plan_[b].second.second;
  }
  send_off_[npeers] = int(a);
  recv_off_[npeers] = int(b);
}

void SharedCellExchange::swap_blocks(double *into, const std::vector<int> &into_off, const double *from,
                                     const std::vector<int> &from_off, int nvalues, int tag)
{
  const std::size_t nv = std::size_t(nvalues);
  requests_.clear();
  for (std::size_t p = 0; p < peer_rank_.size(); p++) {
    const int n = into_off[p + 1] - into_off[p];
    if (n == 0) continue;
    requests_.emplace_back();
    MPI_Irecv(into + into_off[p] * nv, n * nvalues, MPI_DOUBLE, peer_rank_[p], tag, comm_, &requests_.back());
  }
  for (std::size_t p = 0; p < peer_rank_.size(); p++) {
    const int n = from_off[p + 1] - from_off[p];
    if (n == 0) continue;
    requests_.emplace_back();
    // MPI-2 signatures take a non-const send buffer
    MPI_Isend(const_cast<double *>(from) + from_off[p] * nv, n * nvalues, MPI_DOUBLE, peer_rank_[p], tag, comm_,
              &requests_.back());
  }
  MPI_Waitall(int(requests_.size()), requests_.data(), MPI_STATUSES_IGNORE);
}

void SharedCellExchange::complete(double *sums, int stride, int nvalues)
{
  if (nprocs_ == 1) return;
  const std::size_t nsend = send_slots_.size(), nrecv = recv_slots_.size();
  send_buf_.resize(nsend * nvalues);
  recv_buf_.resize(nrecv * nvalues);
  const std::size_t nv = std::size_t(nvalues);

  // partial sums to the owners
  for (std::size_t m = 0; m < nsend; m++)
    for (int v = 0; v < nvalues; v++) send_buf_[m * nv + v] = sums[std::size_t(send_slots_[m]) * stride + v];
  swap_blocks(recv_buf_.data(), recv_off_, send_buf_.data(), send_off_, nvalues, kTagPartial);
  // owners add them in rank order (peers ascending, all above the owner),
  // so every rank ends with the same totals
  for (std::size_t m = 0; m < nrecv; m++)
    for (int v = 0; v < nvalues; v++) sums[std::size_t(recv_slots_[m]) * stride + v] += recv_buf_[m * nv + v];

  // totals back to the contributors
  for (std::size_t m = 0; m < nrecv; m++)
    for (int v = 0; v < nvalues; v++) recv_buf_[m * nv + v] = sums[std::size_t(recv_slots_[m]) * stride + v];
  swap_blocks(send_buf_.data(), send_off_, recv_buf_.data(), recv_off_, nvalues, kTagTotal);
  for (std::size_t m = 0; m < nsend; m++)
    for (int v = 0; v < nvalues; v++) sums[std::size_t(send_slots_[m]) * stride + v] = send_buf_[m * nv + v];

  traffic_ += 2.0 * double(nsend + nrecv) * nvalues;
}

double SharedCellExchange::memory_usage() const
{
  // the directory's hash nodes: next pointer, key and value, cached hash (libstdc++'s layout, about)
  const double dir_node = sizeof(void *) + sizeof(std::pair<const CellId, std::vector<int>>) + sizeof(std::size_t);
  double bytes = double(known_.capacity() * sizeof(Known) + left_.capacity() * sizeof(CellId));
  bytes += double(directory_.size()) * dir_node + double(directory_.bucket_count() * sizeof(void *));
  for (const Known &k : known_.entries()) bytes += double(k.ranks.capacity() * sizeof(int));
  for (const auto &d : directory_) bytes += double(d.second.capacity() * sizeof(int));
  for (const auto &m : out_) bytes += double(m.second.capacity() * sizeof(CellId)) + 4.0 * sizeof(void *);
  for (const auto &m : in_) bytes += double(m.second.capacity() * sizeof(CellId));
  bytes += double(in_.capacity() * sizeof(Message) + changed_.capacity() * sizeof(CellId) +
                  slot_known_.capacity() * sizeof(Known *));
  bytes += double((peer_rank_.capacity() + send_off_.capacity() + recv_off_.capacity() + send_slots_.capacity() +
                   recv_slots_.capacity()) * sizeof(int));
  bytes += double((send_plan_.capacity() + recv_plan_.capacity()) * sizeof(send_plan_[0]));
  bytes += double((send_buf_.capacity() + recv_buf_.capacity()) * sizeof(double) +
                  requests_.capacity() * sizeof(MPI_Request));
  return bytes;
}
