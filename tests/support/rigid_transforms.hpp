// SPDX-License-Identifier: Apache-2.0
// Test poses written the way they are thought of: a rotation vector and a translation.
#pragma once

#include <opencv2/calib3d.hpp>

#include "pipeline/rigid_transform.hpp"

namespace labelpose::test {

/// The transform rotating by `rvec` (Rodrigues, radians) and then translating by `t` (mm).
inline RigidTransform rigid_transform(const cv::Vec3d& rvec, const cv::Vec3d& t) {
  RigidTransform x;
  cv::Rodrigues(rvec, x.R);
  x.t_mm = t;
  return x;
}

}  // namespace labelpose::test
