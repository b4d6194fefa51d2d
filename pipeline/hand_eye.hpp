// SPDX-License-Identifier: Apache-2.0
// Eye-to-hand calibration: cameras fixed above the bin, board on the robot flange ->
// robot_from_cam.
#pragma once

#include <string>
#include <vector>

#include "pipeline/result.hpp"
#include "pipeline/rigid_transform.hpp"

namespace labelpose {

/// One robot pose and the board seen at it.
struct HandEyeObservation {
  std::string name;
  RigidTransform robot_from_flange;  ///< the pose the controller reports (base frame), mm
  RigidTransform cam_from_board;     ///< the board as the (left) camera sees it, mm
};

struct HandEyeOptions {
  enum class Method { kShah, kLi };
  Method method = Method::kShah;
  int min_poses = 3;
  /// Where residuals are measured, in the board frame (the command uses the board centre).
  cv::Vec3d residual_point_in_board_mm{0, 0, 0};
  [[nodiscard]] Status validate() const;
};

struct HandEyePoseResidual {
  std::string name;
  double translation_mm = 0;  ///< residual point through both chains
  double rotation_deg = 0;
};

/// Starts as "failure: not run".
struct HandEyeResult {
  bool success = false;
  std::string message = "failure: not run";
  RigidTransform robot_from_cam;
  RigidTransform flange_from_board;
  std::vector<HandEyePoseResidual> residuals;
  HandEyeReport report;            ///< summary written next to robot_from_cam
  double rotation_spread_deg = 0;  ///< largest rotation between two poses (needs > ~30 deg)
};

/// Solves robot_from_flange_i * flange_from_board = robot_from_cam * cam_from_board_i for
/// robot_from_cam and flange_from_board with OpenCV's robot-world/hand-eye solver
/// (cv::calibrateRobotWorldHandEye), whose eye-in-hand frames map onto ours as:
/// its "world" = our camera, its "camera" = our board, its "gripper" = our flange.
HandEyeResult solve_eye_to_hand(const std::vector<HandEyeObservation>& observations,
                                const HandEyeOptions& options);

}  // namespace labelpose
