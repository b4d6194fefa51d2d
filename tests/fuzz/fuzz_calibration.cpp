// SPDX-License-Identifier: Apache-2.0
// Fuzz target: the OpenCV FileStorage files the daemon reads at start and on SIGHUP, the stereo
// calibration (pipeline/stereo_calibration) and robot_from_cam (pipeline/rigid_transform).
// Accepted files must hold what the pipeline assumes: a validated rig and a proper rotation.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "pipeline/rigid_transform.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace {

void require(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz_calibration: broken rule: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  if (const auto calib = labelpose::parse_stereo_calibration(text, "fuzz-calib.yaml")) {
    require(labelpose::validate(*calib).ok(), "accepted a calibration validate() refuses");
    require(calib->baseline_mm() > 0, "accepted a zero baseline");
  } else {
    require(calib.error().starts_with("fuzz-calib.yaml"), "an error that does not name the file");
  }
  if (const auto t = labelpose::parse_robot_from_cam(text, "fuzz-robot.yaml")) {
    require(std::abs(cv::determinant(t->R) - 1.0) < 1e-3, "accepted an improper rotation");
    require(std::isfinite(t->t_mm[0]) && std::isfinite(t->t_mm[1]) && std::isfinite(t->t_mm[2]),
            "accepted a non-finite translation");
  } else {
    require(t.error().starts_with("fuzz-robot.yaml"), "an error that does not name the file");
  }
  return 0;
}
