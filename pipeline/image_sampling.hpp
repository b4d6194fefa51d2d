// SPDX-License-Identifier: Apache-2.0
// Bilinear sampling of one-channel images, shared by the edge refiner, the photometric refiner and
// the occlusion check.
#pragma once

#include <opencv2/core.hpp>

namespace labelpose {

/// Bilinear sample of a one-channel image of element type T (std::uint8_t, float) at (x, y);
/// false outside the area where all four neighbours exist.
template <typename T>
inline bool sample_bilinear(const cv::Mat& img, double x, double y, double& value) {
  if (!(x >= 0 && y >= 0 && x < img.cols - 1 && y < img.rows - 1)) return false;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  const T* r0 = img.ptr<T>(y0) + x0;
  const T* r1 = img.ptr<T>(y0 + 1) + x0;
  value = (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
  return true;
}

}  // namespace labelpose
