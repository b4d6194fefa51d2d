// SPDX-License-Identifier: Apache-2.0
// Chessboard images rendered through a known camera (with distortion) at known board poses.
#pragma once

#include <opencv2/core.hpp>

#include "pipeline/chessboard_calibration.hpp"
#include "pipeline/rigid_transform.hpp"

namespace labelpose::testing {

/// One camera to render through: the per-pixel viewing rays are computed once.
class ChessboardCamera {
 public:
  ChessboardCamera(const cv::Matx33d& M, const cv::Mat& D, const cv::Size& size);

  /// The board (ChessboardSpec frame, one white square of margin around the pattern) seen at
  /// cam_from_board, antialiased by the pixel footprint, plus Gaussian noise of noise_sigma grey
  /// levels (seeded). Background outside the board is mid grey.
  [[nodiscard]] cv::Mat render(const ChessboardSpec& board, const RigidTransform& cam_from_board,
                               double noise_sigma = 1.5, unsigned seed = 1) const;

  /// Where the board's inner corners project (px), for comparing detections with truth.
  [[nodiscard]] std::vector<cv::Point2f> project_corners(
      const ChessboardSpec& board, const RigidTransform& cam_from_board) const;

 private:
  cv::Matx33d M_;
  cv::Mat D_;
  cv::Size size_;
  cv::Mat rays_;  // CV_64FC2: normalised undistorted (x, y) per pixel centre
};

}  // namespace labelpose::testing
