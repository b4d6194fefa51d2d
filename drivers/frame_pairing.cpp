// SPDX-License-Identifier: Apache-2.0
// take_pair(): nearest-timestamp matching between two short frame queues.
#include "drivers/frame_pairing.hpp"

#include <cstdlib>

namespace labelpose::drivers {

std::optional<FramePair> take_pair(std::deque<CameraFrame>& left, std::deque<CameraFrame>& right,
                                   std::int64_t tolerance_ns, PairPolicy policy,
                                   std::uint64_t& dropped) {
  if (left.empty() || right.empty()) return std::nullopt;
  const std::size_t n = left.size();
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = policy == PairPolicy::kOldest ? k : n - 1 - k;
    // The queues are a few frames long, so a linear nearest search is cheapest.
    std::size_t best = right.size();
    std::int64_t best_dt = 0;
    for (std::size_t j = 0; j < right.size(); ++j) {
      const std::int64_t dt = std::llabs(left[i].timestamp_ns - right[j].timestamp_ns);
      if (best == right.size() || dt < best_dt) {
        best = j;
        best_dt = dt;
      }
    }
    if (best_dt > tolerance_ns) continue;
    FramePair pair{std::move(left[i]), std::move(right[best])};
    dropped += i + best;
    left.erase(left.begin(), left.begin() + static_cast<std::ptrdiff_t>(i) + 1);
    right.erase(right.begin(), right.begin() + static_cast<std::ptrdiff_t>(best) + 1);
    return pair;
  }
  return std::nullopt;
}

}  // namespace labelpose::drivers
