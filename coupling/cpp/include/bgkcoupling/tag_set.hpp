// bgkcoupling/tag_set.hpp - duplicate detection over the tags of one message
// without hashing: LIGGGHTS tags are dense (1..natoms), so a table indexed by
// tag, stamped with a pass number, answers "seen in this pass?" in one load.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace bgkcoupling {

class TagSet {
 public:
  /// Index of a tag that `tags` holds twice, or -1 if all tags are distinct.
  /// Negative tags never come from LIGGGHTS; they are compared by sorting.
  std::int64_t first_duplicate(const std::int64_t* tags, std::size_t n) {
    if (n < 2) return -1;
    std::int64_t lo = tags[0], hi = tags[0];
    for (std::size_t i = 1; i < n; ++i) {
      lo = std::min(lo, tags[i]);
      hi = std::max(hi, tags[i]);
    }
    // the table pays for itself when it is not much larger than the message
    // (one rank's share of a large system): else sort a copy
    if (lo < 0 || static_cast<std::uint64_t>(hi) >= kDenseFactor * n + kDenseMinimum) return sorted_duplicate(tags, n);
    const std::size_t size = static_cast<std::size_t>(hi) + 1;
    if (stamp_.size() < size) stamp_.resize(size, 0);
    if (++pass_ == 0) {  // wrapped: forget every stamp
      std::fill(stamp_.begin(), stamp_.end(), 0);
      pass_ = 1;
    }
    for (std::size_t i = 0; i < n; ++i) {
      std::uint32_t& s = stamp_[static_cast<std::size_t>(tags[i])];
      if (s == pass_) return static_cast<std::int64_t>(i);
      s = pass_;
    }
    return -1;
  }

  /// Bytes held by the table.
  std::size_t memory() const { return stamp_.capacity() * sizeof(std::uint32_t); }

 private:
  static constexpr std::uint64_t kDenseFactor = 64;
  static constexpr std::uint64_t kDenseMinimum = 1u << 20;

  std::int64_t sorted_duplicate(const std::int64_t* tags, std::size_t n) {
    order_.resize(n);
    for (std::size_t i = 0; i < n; ++i) order_[i] = i;
    std::sort(order_.begin(), order_.end(), [tags](std::size_t a, std::size_t b) { return tags[a] < tags[b]; });
    for (std::size_t k = 1; k < n; ++k)
      if (tags[order_[k]] == tags[order_[k - 1]]) return static_cast<std::int64_t>(order_[k]);
    return -1;
  }

  std::vector<std::uint32_t> stamp_;  ///< pass in which each tag was last seen
  std::uint32_t pass_ = 0;            ///< current pass
  std::vector<std::size_t> order_;    ///< sort buffer of the sparse path
};

}  // namespace bgkcoupling
