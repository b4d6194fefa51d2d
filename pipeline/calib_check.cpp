// SPDX-License-Identifier: Apache-2.0
// Triangulating a board with the rig calibration and judging the calibration from it.
#include "pipeline/calib_check.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/calib3d.hpp>

namespace labelpose {

Result<TriangulatedBoard> triangulate_board(const StereoCalibration& calib,
                                            const ChessboardSpec& board,
                                            const std::vector<cv::Point2f>& left_px,
                                            const std::vector<cv::Point2f>& right_px) {
  const auto object = board.object_points_mm();
  if (left_px.size() != object.size() || right_px.size() != object.size()) {
    return Error{"corner count does not match the board"};
  }
  std::vector<cv::Point2d> l(left_px.begin(), left_px.end()), r(right_px.begin(), right_px.end());
  std::vector<cv::Point2d> ln, rn;
  cv::undistortPoints(l, ln, calib.M1, calib.D1);  // normalised image coordinates
  cv::undistortPoints(r, rn, calib.M2, calib.D2);
  cv::Matx34d P1 = cv::Matx34d::eye(), P2;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) P2(i, j) = calib.R(i, j);
    P2(i, 3) = calib.T[i];
  }
  cv::Mat X;
  cv::triangulatePoints(P1, P2, ln, rn, X);
  X.convertTo(X, CV_64F);
  TriangulatedBoard out;
  const int n = static_cast<int>(object.size());
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (int i = 0; i < n; ++i) {
    const double w = X.at<double>(3, i);
    const cv::Vec3d p(X.at<double>(0, i) / w, X.at<double>(1, i) / w, X.at<double>(2, i) / w);
    out.corners_in_cam_mm.push_back(p);
    src.col(i) << object[static_cast<size_t>(i)].x, object[static_cast<size_t>(i)].y, 0.0;
    dst.col(i) << p[0], p[1], p[2];
  }
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, false);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out.cam_from_board.R(i, j) = T(i, j);
    out.cam_from_board.t_mm[i] = T(i, 3);
  }
  double fit = 0;
  for (int i = 0; i < n; ++i) {
    const cv::Vec3d model(src(0, i), src(1, i), 0.0);
    fit += std::pow(
        cv::norm(out.cam_from_board.apply(model) - out.corners_in_cam_mm[static_cast<size_t>(i)]),
        2);
  }
  out.fit_rms_mm = std::sqrt(fit / n);
  std::vector<double> d;
  const int cols = board.inner_corners.width, rows = board.inner_corners.height;
  for (int rr = 0; rr < rows; ++rr) {
    for (int c = 0; c < cols; ++c) {
      const auto& p = out.corners_in_cam_mm[static_cast<size_t>(rr * cols + c)];
      if (c + 1 < cols)
        d.push_back(cv::norm(p - out.corners_in_cam_mm[static_cast<size_t>(rr * cols + c + 1)]));
      if (rr + 1 < rows)
        d.push_back(cv::norm(p - out.corners_in_cam_mm[static_cast<size_t>((rr + 1) * cols + c)]));
    }
  }
  double sum = 0, sq = 0;
  for (double v : d) sum += v;
  out.square_mean_mm = sum / static_cast<double>(d.size());
  for (double v : d) sq += (v - out.square_mean_mm) * (v - out.square_mean_mm);
  out.square_std_mm = std::sqrt(sq / static_cast<double>(d.size()));
  const cv::Vec3d centre_in_board((cols - 1) * board.square_mm / 2,
                                  (rows - 1) * board.square_mm / 2, 0);
  out.distance_mm = cv::norm(out.cam_from_board.apply(centre_in_board));
  return out;
}

Status CalibrationCheckOptions::validate() const {
  if (!(max_epipolar_px > 0)) return Status::Fail("max_epipolar_px: must be positive");
  if (!(max_scale_error_pct > 0)) return Status::Fail("max_scale_error_pct: must be positive");
  return Status::Ok();
}

Result<CalibrationCheck> check_calibration(const StereoCalibration& calib,
                                           const ChessboardSpec& board, const cv::Size& image_size,
                                           const std::vector<cv::Point2f>& left_px,
                                           const std::vector<cv::Point2f>& right_px,
                                           const CalibrationCheckOptions& options) {
  if (auto s = options.validate(); !s) return Error{s.error()};
  if (auto s = board.validate(); !s) return Error{s.error()};
  auto tri = triangulate_board(calib, board, left_px, right_px);
  if (!tri) return Error{tri.error()};
  CalibrationCheck c;
  c.board = std::move(*tri);
  c.epipolar = symmetric_epipolar_error(calib, left_px, right_px);
  c.rectified_row_px = rectified_row_error_px(calib, image_size, left_px, right_px);
  c.scale_error_pct = (c.board.square_mean_mm / board.square_mm - 1.0) * 100.0;
  c.pass = c.epipolar.mean_px <= options.max_epipolar_px &&
           std::abs(c.scale_error_pct) <= options.max_scale_error_pct;
  return c;
}

}  // namespace labelpose
