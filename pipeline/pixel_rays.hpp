// SPDX-License-Identifier: Apache-2.0
// Undistorted normalised coordinates of a camera's integer pixels, computed once and kept.
#pragma once

#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/lens_distortion.hpp"

namespace labelpose {

/// The normalised coordinates (x/z, y/z) of the rays through the integer pixels of one camera,
/// from undistort_points_precise(). The photometric refiner needs them for every pixel of every
/// label at every frame (60-80 ns a pixel, 170-400 ns in cv::undistortPoints); the pixels are
/// the same each frame, so they are computed a 32x32 tile at a time on first use and kept
/// (16 bytes a pixel). The table is left unwritten until its tile is filled, so that only the
/// pages of tiles in use are ever touched: zeroing all 19.7 MB of a 1280x960 camera's (4 800
/// pages) cost a `labelpose detect` run 3 200 page faults more than filling its tiles does. The
/// values are exactly those of undistort_points_precise() on the same pixels. Thread-safe.
class PixelRays {
 public:
  PixelRays(const cv::Matx33d& camera_matrix, const cv::Mat& dist, cv::Size image_size);
  PixelRays(const PixelRays&) = delete;
  PixelRays& operator=(const PixelRays&) = delete;

  [[nodiscard]] cv::Size image_size() const { return size_; }

  /// out[i] = the normalised coordinates of px[i]; pixels outside the image are undistorted
  /// directly.
  void lookup(const std::vector<cv::Point>& px, std::vector<cv::Point2d>& out) const;

 private:
  static constexpr int kTile = 32;
  void fill_tile(int tx, int ty) const;
  // The table's x, y pair of pixel (x, y).
  [[nodiscard]] double* entry(int x, int y) const {
    return &table_[2 * (static_cast<size_t>(y) * size_.width + x)];
  }

  cv::Matx33d camera_matrix_;
  cv::Mat dist_;
  cv::Size size_;
  int tiles_x_ = 0, tiles_y_ = 0;
  std::unique_ptr<std::once_flag[]> filled_;
  // Row-major x, y pairs, each written once per tile under filled_ and read only after it.
  std::unique_ptr<double[]> table_;
};

}  // namespace labelpose
