// SPDX-License-Identifier: Apache-2.0
// Pairing of left/right frames by timestamp, for hardware-triggered and free-running cameras.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <utility>

#include "drivers/stereo_source.hpp"

namespace labelpose::drivers {

/// kOldest: the oldest matching pair (hardware trigger: every pulse yields one pair, in order).
/// kNewest: the newest matching pair (freerun: the latest scene, older frames are stale).
enum class PairPolicy { kOldest, kNewest };

struct FramePair {
  CameraFrame left;
  CameraFrame right;
};

/// Looks in two arrival-ordered queues for a left/right pair whose timestamps differ by at most
/// `tolerance_ns`. On success removes the pair and every frame older than it from both queues
/// (adding their number to `dropped`); frames newer than the pair stay for a later call. Without
/// a match the queues are left as they are.
std::optional<FramePair> take_pair(std::deque<CameraFrame>& left, std::deque<CameraFrame>& right,
                                   std::int64_t tolerance_ns, PairPolicy policy,
                                   std::uint64_t& dropped);

}  // namespace labelpose::drivers
