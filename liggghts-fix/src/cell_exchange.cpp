#include "cell_exchange.h"

#include <algorithm>
#include <numeric>

using namespace BGK;

CellExchange::CellExchange(MPI_Comm world) : world_(world)
{
  MPI_Comm_size(world_, &nprocs_);
  MPI_Comm_rank(world_, &me_);
  send_counts_.assign(nprocs_, 0);
  send_displs_.assign(nprocs_, 0);
  recv_counts_.assign(nprocs_, 0);
  recv_displs_.assign(nprocs_, 0);
}

void CellExchange::plan(CellMap &cells)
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

void CellExchange::complete(double *sums, int stride, int nvalues)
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
