// SPDX-License-Identifier: Apache-2.0
// Eye-to-hand solve on cv::calibrateRobotWorldHandEye, plus residuals through both chains.
#include "pipeline/hand_eye.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>

namespace labelpose {

Status HandEyeOptions::validate() const {
  if (min_poses < 3) return Status::Fail("min_poses: at least 3 poses are needed");
  return Status::Ok();
}

HandEyeResult solve_eye_to_hand(const std::vector<HandEyeObservation>& obs,
                                const HandEyeOptions& options) {
  HandEyeResult out;
  if (auto s = options.validate(); !s) return out.message = s.error(), out;
  if (static_cast<int>(obs.size()) < options.min_poses) {
    out.message = "only " + std::to_string(obs.size()) + " usable poses; at least " +
                  std::to_string(options.min_poses) + " are needed";
    return out;
  }
  for (size_t i = 0; i < obs.size(); ++i) {
    for (size_t j = i + 1; j < obs.size(); ++j) {
      out.rotation_spread_deg =
          std::max(out.rotation_spread_deg,
                   rotation_difference_deg(obs[i].robot_from_flange.R, obs[j].robot_from_flange.R));
    }
  }
  if (out.rotation_spread_deg < 1.0) {
    out.message = "the robot poses hardly rotate (largest difference " +
                  std::to_string(out.rotation_spread_deg) +
                  " deg): the rotation of robot_from_cam is unobservable; tilt the flange";
    return out;
  }
  // In OpenCV's naming: world2cam = board_from_cam, base2gripper = flange_from_robot.
  std::vector<cv::Mat> R_world2cam, t_world2cam, R_base2gripper, t_base2gripper;
  for (const auto& o : obs) {
    const auto board_from_cam = o.cam_from_board.inverse();
    const auto flange_from_robot = o.robot_from_flange.inverse();
    R_world2cam.push_back(cv::Mat(board_from_cam.R));
    t_world2cam.push_back(cv::Mat(board_from_cam.t_mm));
    R_base2gripper.push_back(cv::Mat(flange_from_robot.R));
    t_base2gripper.push_back(cv::Mat(flange_from_robot.t_mm));
  }
  cv::Mat R_base2world, t_base2world, R_gripper2cam, t_gripper2cam;
  try {
    cv::calibrateRobotWorldHandEye(R_world2cam, t_world2cam, R_base2gripper, t_base2gripper,
                                   R_base2world, t_base2world, R_gripper2cam, t_gripper2cam,
                                   options.method == HandEyeOptions::Method::kShah
                                       ? cv::CALIB_ROBOT_WORLD_HAND_EYE_SHAH
                                       : cv::CALIB_ROBOT_WORLD_HAND_EYE_LI);
  } catch (const cv::Exception& e) {
    out.message = "hand-eye solve failed in OpenCV: " + e.msg;
    return out;
  }
  // base2world = cam_from_robot; gripper2cam = board_from_flange.
  RigidTransform cam_from_robot, board_from_flange;
  cam_from_robot.R = cv::Matx33d(R_base2world);
  cam_from_robot.t_mm = cv::Vec3d(t_base2world.reshape(1, 3));
  board_from_flange.R = cv::Matx33d(R_gripper2cam);
  board_from_flange.t_mm = cv::Vec3d(t_gripper2cam.reshape(1, 3));
  out.robot_from_cam = cam_from_robot.inverse();
  out.flange_from_board = board_from_flange.inverse();

  double t_sq = 0, r_sq = 0;
  for (const auto& o : obs) {
    const auto via_cam = compose(out.robot_from_cam, o.cam_from_board);
    const auto via_flange = compose(o.robot_from_flange, out.flange_from_board);
    HandEyePoseResidual res;
    res.name = o.name;
    res.translation_mm = cv::norm(via_cam.apply(options.residual_point_in_board_mm) -
                                  via_flange.apply(options.residual_point_in_board_mm));
    res.rotation_deg = rotation_difference_deg(via_cam.R, via_flange.R);
    t_sq += res.translation_mm * res.translation_mm;
    r_sq += res.rotation_deg * res.rotation_deg;
    out.report.residual_translation_max_mm =
        std::max(out.report.residual_translation_max_mm, res.translation_mm);
    out.report.residual_rotation_max_deg =
        std::max(out.report.residual_rotation_max_deg, res.rotation_deg);
    out.residuals.push_back(res);
  }
  const double n = static_cast<double>(obs.size());
  out.report.poses_used = static_cast<int>(obs.size());
  out.report.residual_translation_rms_mm = std::sqrt(t_sq / n);
  out.report.residual_rotation_rms_deg = std::sqrt(r_sq / n);
  out.report.method = options.method == HandEyeOptions::Method::kShah
                          ? "opencv calibrateRobotWorldHandEye SHAH (eye-to-hand)"
                          : "opencv calibrateRobotWorldHandEye LI (eye-to-hand)";
  out.success = true;
  out.message = "ok";
  return out;
}

}  // namespace labelpose
