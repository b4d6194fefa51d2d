// SPDX-License-Identifier: Apache-2.0
// A chessboard seen by the calibrated rig: triangulated corners, board pose, and the checks a
// technician runs on a bumped rig (epipolar error, square size against the nominal one).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/chessboard_calibration.hpp"
#include "pipeline/result.hpp"
#include "pipeline/rigid_transform.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// The board triangulated in the left camera frame.
struct TriangulatedBoard {
  std::vector<cv::Vec3d> corners_in_cam_mm;  ///< same order as ChessboardSpec::object_points_mm()
  RigidTransform cam_from_board;             ///< rigid fit of the nominal board to the corners
  double fit_rms_mm = 0;                     ///< residual of that fit
  double square_mean_mm = 0;                 ///< mean distance of neighbouring corners
  double square_std_mm = 0;
  double distance_mm = 0;  ///< board centre to the left camera centre
};

/// Undistorts both corner sets, triangulates them (left camera frame, mm) and fits the nominal
/// board to them. Errors when the corner counts do not match the board.
Result<TriangulatedBoard> triangulate_board(const StereoCalibration& calib,
                                            const ChessboardSpec& board,
                                            const std::vector<cv::Point2f>& left_px,
                                            const std::vector<cv::Point2f>& right_px);

/// Thresholds of `labelpose check-calib`.
struct CalibrationCheckOptions {
  double max_epipolar_px = 0.5;      ///< mean symmetric epipolar distance
  double max_scale_error_pct = 0.5;  ///< |square_mean / square_mm - 1|
  [[nodiscard]] Status validate() const;
};

struct CalibrationCheck {
  bool pass = false;
  EpipolarError epipolar;
  double rectified_row_px = 0;
  TriangulatedBoard board;
  double scale_error_pct = 0;  ///< (square_mean / square_mm - 1) * 100
};

Result<CalibrationCheck> check_calibration(const StereoCalibration& calib,
                                           const ChessboardSpec& board, const cv::Size& image_size,
                                           const std::vector<cv::Point2f>& left_px,
                                           const std::vector<cv::Point2f>& right_px,
                                           const CalibrationCheckOptions& options);

}  // namespace labelpose
