// SPDX-License-Identifier: Apache-2.0
// A rigid transform between two frames, and the robot_from_cam file written by `labelpose handeye`.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "pipeline/result.hpp"

namespace labelpose {

/// The transform b_from_a:  x_in_b = R * x_in_a + t_mm.  Name variables after both frames, e.g.
/// robot_from_cam maps points in the (left) camera frame to the robot base frame.
struct RigidTransform {
  cv::Matx33d R = cv::Matx33d::eye();
  cv::Vec3d t_mm{0, 0, 0};

  /// x_in_b for a point x_in_a (mm).
  [[nodiscard]] cv::Vec3d apply(const cv::Vec3d& x_in_a) const { return R * x_in_a + t_mm; }
  /// Rotates a direction (no translation).
  [[nodiscard]] cv::Vec3d rotate(const cv::Vec3d& v_in_a) const { return R * v_in_a; }
  /// a_from_b.
  [[nodiscard]] RigidTransform inverse() const;
  /// Homogeneous 4x4 [R t; 0 0 0 1] (mm).
  [[nodiscard]] cv::Matx44d matrix() const;
};

/// c_from_a = c_from_b * b_from_a.
RigidTransform compose(const RigidTransform& c_from_b, const RigidTransform& b_from_a);

/// Reads a homogeneous 4x4 (mm). Checks the last row and that the 3x3 block is a proper
/// rotation to `tolerance` (max |R R^T - I| and |det R - 1|); re-orthonormalises it so small
/// rounding in a text file does not accumulate.
Result<RigidTransform> rigid_transform_from_matrix(const cv::Matx44d& m, double tolerance = 1e-4);

/// Angle (deg) of the rotation a^T b: how far apart two orientations are.
double rotation_difference_deg(const cv::Matx33d& a, const cv::Matx33d& b);

/// What the hand-eye solve reports alongside robot_from_cam (written as metadata; the daemon
/// only needs the transform).
struct HandEyeReport {
  int poses_used = 0;
  double residual_translation_rms_mm = 0;  ///< board-point spread through the solved chain
  double residual_translation_max_mm = 0;
  double residual_rotation_rms_deg = 0;
  double residual_rotation_max_deg = 0;
  std::string method;            ///< solver name, e.g. "opencv calibrateRobotWorldHandEye SHAH"
  std::string calibration_file;  ///< the stereo calibration the camera frame belongs to
};

/// Writes OpenCV FileStorage YAML: key `robot_from_cam` (4x4 opencv-matrix, mm) plus the report.
Status save_robot_from_cam(const RigidTransform& robot_from_cam, const HandEyeReport& report,
                           const std::string& path);

/// Reads the file save_robot_from_cam writes (only `robot_from_cam` is required). Errors name
/// the file and the key.
Result<RigidTransform> load_robot_from_cam(const std::string& path);
/// The same for the file's text; `name` is used in messages.
Result<RigidTransform> parse_robot_from_cam(const std::string& text, const std::string& name);

}  // namespace labelpose
