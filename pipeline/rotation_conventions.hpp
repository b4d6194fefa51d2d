// SPDX-License-Identifier: Apache-2.0
// Rotation matrix <-> the orientation conventions robot controllers speak (KUKA, Fanuc, ...).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/result.hpp"

namespace labelpose {

/// How an orientation is written as numbers. All matrices here are active rotations that map
/// vectors of the rotated frame into the reference frame (the R of a RigidTransform).
enum class RotationConvention {
  kKukaABC,         ///< intrinsic Z-Y'-X'': A about z, B about y', C about x'' (deg);
                    ///< R = Rz(A) Ry(B) Rx(C); values {A, B, C}
  kFanucWPR,        ///< fixed X-Y-Z: W about x, then P about y, then R about z (deg);
                    ///< R = Rz(R) Ry(P) Rx(W); values {W, P, R}
  kQuaternion,      ///< unit quaternion {w, x, y, z}, w >= 0
  kRotationVector,  ///< axis * angle {rx, ry, rz}, angle in radians, |angle| <= pi
};

/// "kuka_abc", "fanuc_wpr", "quaternion", "rotation_vector".
Result<RotationConvention> parse_rotation_convention(std::string_view name);
const char* to_string(RotationConvention convention);

/// 4 for kQuaternion, 3 otherwise.
int value_count(RotationConvention convention);

/// Orientation numbers for a rotation matrix (assumed proper; not checked on this hot path).
/// Euler angles come back in (-180, 180] with the middle angle in [-90, 90]. At the gimbal lock
/// (middle angle = +-90 deg) the first and third angles are coupled; the one applied last in
/// the intrinsic reading (C for KUKA, W for Fanuc) is then set to 0.
std::vector<double> rotation_to_convention(const cv::Matx33d& R, RotationConvention convention);

/// The rotation matrix for orientation numbers. Errors: wrong count, non-finite values, or a
/// zero quaternion (a non-unit quaternion is normalised).
Result<cv::Matx33d> convention_to_rotation(const std::vector<double>& values,
                                           RotationConvention convention);

}  // namespace labelpose
