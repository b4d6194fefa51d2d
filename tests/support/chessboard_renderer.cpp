// SPDX-License-Identifier: Apache-2.0
// Ray-casting chessboard renderer: each pixel's undistorted ray meets the board plane.
#include "tests/support/chessboard_renderer.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>

namespace labelpose::testing {

ChessboardCamera::ChessboardCamera(const cv::Matx33d& M, const cv::Mat& D, const cv::Size& size)
    : M_(M), D_(D.clone()), size_(size) {
  std::vector<cv::Point2d> px;
  px.reserve(static_cast<size_t>(size.area()));
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) px.emplace_back(x, y);
  }
  std::vector<cv::Point2d> rays;
  // Iterative undistortion converges to ~1e-6 px with enough iterations for moderate lenses.
  cv::undistortPoints(px, rays, M, D, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-12));
  rays_ = cv::Mat(rays, true).reshape(2, size.height);
}

cv::Mat ChessboardCamera::render(const ChessboardSpec& board, const RigidTransform& cam_from_board,
                                 double noise_sigma, unsigned seed) const {
  const cv::Matx33d Rt = cam_from_board.R.t();
  const cv::Vec3d n(cam_from_board.R(0, 2), cam_from_board.R(1, 2), cam_from_board.R(2, 2));
  const double n_dot_t = n.dot(cam_from_board.t_mm);
  const double s = board.square_mm;
  const int cols = board.inner_corners.width, rows = board.inner_corners.height;
  // Board coordinates (mm) per pixel; NaN where the ray misses the plane's front.
  cv::Mat bx(size_, CV_64F), by(size_, CV_64F);
  for (int y = 0; y < size_.height; ++y) {
    for (int x = 0; x < size_.width; ++x) {
      const cv::Vec2d r = rays_.at<cv::Vec2d>(y, x);
      const cv::Vec3d d(r[0], r[1], 1.0);
      const double denom = n.dot(d);
      const double t = denom != 0 ? n_dot_t / denom : -1;
      if (t <= 0) {
        bx.at<double>(y, x) = by.at<double>(y, x) = NAN;
        continue;
      }
      const cv::Vec3d b = Rt * (d * t - cam_from_board.t_mm);
      bx.at<double>(y, x) = b[0];
      by.at<double>(y, x) = b[1];
    }
  }
  // Box-filtered sign of a square wave: linear across an edge over the pixel footprint w.
  auto wave = [s](double v, double w) {
    const double f = v / s;
    const double d = (f - std::round(f)) * s;  // signed distance to the nearest edge
    const double parity = (static_cast<long>(std::floor(f)) % 2 == 0) ? 1.0 : -1.0;
    return parity * std::clamp(2.0 * std::abs(d) / std::max(w, 1e-9), 0.0, 1.0);
  };
  cv::Mat img(size_, CV_64F);
  constexpr double kBlack = 35, kWhite = 215, kBackground = 110;
  for (int y = 0; y < size_.height; ++y) {
    for (int x = 0; x < size_.width; ++x) {
      const double u = bx.at<double>(y, x), v = by.at<double>(y, x);
      double value = kBackground;
      if (std::isfinite(u)) {
        const int xn = std::min(x + 1, size_.width - 1), xp = std::max(x - 1, 0);
        const int yn = std::min(y + 1, size_.height - 1), yp = std::max(y - 1, 0);
        const double wu = 0.5 * std::max(std::abs(bx.at<double>(y, xn) - bx.at<double>(y, xp)),
                                         std::abs(bx.at<double>(yn, x) - bx.at<double>(yp, x)));
        const double wv = 0.5 * std::max(std::abs(by.at<double>(y, xn) - by.at<double>(y, xp)),
                                         std::abs(by.at<double>(yn, x) - by.at<double>(yp, x)));
        const bool pattern = u > -s && u < cols * s && v > -s && v < rows * s;
        const bool margin = u > -2 * s && u < (cols + 1) * s && v > -2 * s && v < (rows + 1) * s;
        if (pattern) {
          // Square (i, j) with i + j even is black; (-1, -1) is the top-left square.
          const double c = -wave(u, wu) * wave(v, wv);
          value = 0.5 * (kBlack + kWhite) + 0.5 * (kWhite - kBlack) * c;
        } else if (margin) {
          value = kWhite;
        }
      }
      img.at<double>(y, x) = value;
    }
  }
  if (noise_sigma > 0) {
    cv::Mat noise(size_, CV_64F);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, noise_sigma);
    img += noise;
  }
  cv::Mat out;
  img.convertTo(out, CV_8U);
  return out;
}

std::vector<cv::Point2f> ChessboardCamera::project_corners(
    const ChessboardSpec& board, const RigidTransform& cam_from_board) const {
  cv::Vec3d rvec;
  cv::Rodrigues(cam_from_board.R, rvec);
  std::vector<cv::Point2f> px;
  cv::projectPoints(board.object_points_mm(), rvec, cam_from_board.t_mm, M_, D_, px);
  return px;
}

}  // namespace labelpose::testing
