// SPDX-License-Identifier: Apache-2.0
// The sub-sample position of an edge on a derivative profile, shared by the edge refiner and the
// edge-on-plane check.
#pragma once

#include <algorithm>
#include <cmath>

namespace labelpose {

/// Centroid (in samples) of the positive part of `sign * d[k]`, k in [0, n), within
/// `half_window` samples of `start` (the peak), computed twice, the second time around the first
/// centroid. The peak itself is biased toward pixel boundaries on a bilinearly interpolated
/// profile, whose derivative is piecewise constant per pixel; its integral moments are exact.
inline double edge_centroid(const double* d, int n, int start, int half_window, double sign = 1.0) {
  double centre = start;
  for (int round = 0; round < 2; ++round) {
    const int c = static_cast<int>(std::lround(centre));
    double m0 = 0, m1 = 0;
    for (int k = std::max(0, c - half_window); k <= std::min(n - 1, c + half_window); ++k) {
      const double g = std::max(0.0, sign * d[k]);
      m0 += g;
      m1 += g * k;
    }
    if (m0 <= 0) break;
    centre = m1 / m0;
  }
  return centre;
}

}  // namespace labelpose
