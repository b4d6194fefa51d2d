// SPDX-License-Identifier: Apache-2.0
#include "pipeline/pixel_rays.hpp"

namespace labelpose {

PixelRays::PixelRays(const cv::Matx33d& camera_matrix, const cv::Mat& dist, cv::Size image_size)
    : camera_matrix_(camera_matrix),
      dist_(dist.clone()),
      size_(image_size),
      tiles_x_((image_size.width + kTile - 1) / kTile),
      tiles_y_((image_size.height + kTile - 1) / kTile),
      filled_(std::make_unique<std::once_flag[]>(static_cast<size_t>(tiles_x_) * tiles_y_)),
      table_(std::make_unique_for_overwrite<double[]>(2 * static_cast<size_t>(image_size.area()))) {
}

void PixelRays::fill_tile(int tx, int ty) const {
  const int x0 = tx * kTile, y0 = ty * kTile;
  const int x1 = std::min(size_.width, x0 + kTile), y1 = std::min(size_.height, y0 + kTile);
  std::vector<cv::Point2d> px, norm;
  px.reserve(static_cast<size_t>(kTile) * kTile);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) px.emplace_back(x, y);
  undistort_points_precise(px, camera_matrix_, dist_, norm);
  size_t k = 0;
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x, ++k) {
      double* e = entry(x, y);
      e[0] = norm[k].x;
      e[1] = norm[k].y;
    }
  }
}

void PixelRays::lookup(const std::vector<cv::Point>& px, std::vector<cv::Point2d>& out) const {
  out.resize(px.size());
  const cv::Rect image(0, 0, size_.width, size_.height);
  std::vector<cv::Point2d> outside;
  std::vector<size_t> outside_index;
  for (size_t i = 0; i < px.size(); ++i) {
    const cv::Point p = px[i];
    if (!image.contains(p)) {
      outside.emplace_back(p.x, p.y);
      outside_index.push_back(i);
      continue;
    }
    const int tx = p.x / kTile, ty = p.y / kTile;
    std::call_once(filled_[static_cast<size_t>(ty) * tiles_x_ + tx],
                   [this, tx, ty] { fill_tile(tx, ty); });
    const double* e = entry(p.x, p.y);
    out[i] = cv::Point2d(e[0], e[1]);
  }
  if (!outside.empty()) {
    std::vector<cv::Point2d> norm;
    undistort_points_precise(outside, camera_matrix_, dist_, norm);
    for (size_t k = 0; k < outside.size(); ++k) out[outside_index[k]] = norm[k];
  }
}

}  // namespace labelpose
