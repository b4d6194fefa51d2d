// SPDX-License-Identifier: Apache-2.0
// Fuzz target: the robot pose file of `labelpose handeye` (config/robot_poses).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "config/robot_poses.hpp"

namespace {

void require(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz_robot_poses: broken rule: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto poses = labelpose::config::parse_robot_poses(text, "fuzz-poses.yaml");
  if (!poses) {
    require(poses.error().starts_with("fuzz-poses.yaml"), "an error that does not name the file");
    return 0;
  }
  require(!poses->empty(), "accepted a file without poses");
  for (const auto& p : *poses) {
    // The hand-eye solver takes these as proper rotations and finite millimetres.
    require(std::abs(cv::determinant(p.R) - 1.0) < 1e-3, "a pose with an improper rotation");
    for (int i = 0; i < 3; ++i) require(std::isfinite(p.t_mm[i]), "a non-finite position");
  }
  return 0;
}
