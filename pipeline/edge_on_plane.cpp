// SPDX-License-Identifier: Apache-2.0
#include "pipeline/edge_on_plane.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "pipeline/edge_profile.hpp"
#include "pipeline/image_sampling.hpp"
#include "pipeline/lens_distortion.hpp"

namespace labelpose {
namespace {

// Profiles across the edge, one a pixel along its middle (kEdgeCheckSpan of it: its ends are
// corners of the outline, rounded by the blur), sampled every kEdgeCheckStepPx over
// +-kEdgeCheckHalfWidthPx.
constexpr double kEdgeCheckSpan = 0.6;
constexpr double kEdgeCheckStepPx = 0.25;
constexpr double kEdgeCheckHalfWidthPx = 5.0;
// Fewer profiles inside both images than this, and the check says nothing.
constexpr int kEdgeCheckMinProfiles = 3;
// This image's edge is looked for within this distance of the line given (the detector's
// corners of a thresholded region are good to a pixel), the other image's within
// kEdgeCheckSearchPx of this image's.
constexpr double kEdgeCheckLinePx = 2.0;
constexpr double kEdgeCheckSearchPx = 3.0;
// The edge's position is the centroid of the derivative within this distance of its peak (as the
// edge refiner's), two rounds.
constexpr double kEdgeCheckCentroidPx = 1.25;
// The other image's edge at least this share of this image's: the cameras' gains and blurs differ
// by a few tens of percent, not by half.
constexpr double kEdgeCheckMinStrength = 0.5;

// The edge's position on a derivative profile (in samples) around its peak `k`.
double edge_check_centroid(const std::vector<double>& d, int k) {
  return edge_centroid(d.data(), static_cast<int>(d.size()), k,
                       static_cast<int>(kEdgeCheckCentroidPx / kEdgeCheckStepPx));
}

// The strongest positive sample of `d` within [lo, hi], or -1.
int edge_check_peak(const std::vector<double>& d, int lo, int hi) {
  int best = -1;
  for (int k = std::max(0, lo); k <= std::min(static_cast<int>(d.size()) - 1, hi); ++k)
    if (d[k] > 0 && (best < 0 || d[k] > d[best])) best = k;
  return best;
}

}  // namespace

EdgeOnPlane check_edge_on_plane(const cv::Mat& from_gray, const cv::Mat& to_gray,
                                const StereoCalibration& calib, bool from_left,
                                const std::array<cv::Point2d, 2>& edge_px,
                                const cv::Point2d& inside_px, const Plane& plane) {
  EdgeOnPlane out;
  if (from_gray.empty() || to_gray.empty() || from_gray.type() != CV_8UC1 ||
      to_gray.type() != CV_8UC1)
    return out;
  const cv::Point2d a = edge_px[0], b = edge_px[1];
  const double len = cv::norm(b - a);
  const int profiles = static_cast<int>(std::lround(kEdgeCheckSpan * len));
  if (profiles < kEdgeCheckMinProfiles) return out;
  const cv::Point2d dir = (b - a) * (1.0 / len);
  cv::Point2d nrm(-dir.y, dir.x);
  // Grey rises toward the label's paper: profiles run from outside the edge in.
  if (nrm.dot(inside_px - a) < 0) nrm = -nrm;
  const int half = static_cast<int>(kEdgeCheckHalfWidthPx / kEdgeCheckStepPx);
  const int steps = 2 * half + 1;

  std::vector<cv::Point2d> from_px;
  from_px.reserve(static_cast<size_t>(profiles) * steps);
  for (int p = 0; p < profiles; ++p) {
    const double t = len * (0.5 - 0.5 * kEdgeCheckSpan + kEdgeCheckSpan * (p + 0.5) / profiles);
    for (int k = 0; k < steps; ++k)
      from_px.push_back(a + dir * t + nrm * ((k - half) * kEdgeCheckStepPx));
  }
  // Each sample carried through the plane into the other camera.
  std::vector<cv::Point2d> ray, to_px;
  undistort_points_precise(from_px, from_left ? calib.M1 : calib.M2,
                           from_left ? calib.D1 : calib.D2, ray);
  if (!transfer_through_plane(calib, plane, ray, from_left, to_px)) return out;

  // The mean profile across the edge in each image, over the profiles inside both.
  std::vector<double> mean_from(steps, 0.0), mean_to(steps, 0.0), vf(steps), vt(steps);
  int used = 0;
  for (int p = 0; p < profiles; ++p) {
    bool inside = true;
    for (int k = 0; k < steps && inside; ++k) {
      const size_t i = static_cast<size_t>(p) * steps + k;
      inside = sample_bilinear<std::uint8_t>(from_gray, from_px[i].x, from_px[i].y, vf[k]) &&
               sample_bilinear<std::uint8_t>(to_gray, to_px[i].x, to_px[i].y, vt[k]);
    }
    if (!inside) continue;
    for (int k = 0; k < steps; ++k) {
      mean_from[k] += vf[k];
      mean_to[k] += vt[k];
    }
    ++used;
  }
  if (used < kEdgeCheckMinProfiles) return out;
  // Derivatives across the edge (grey levels a pixel), sample k at offset (k + 1 - half) steps.
  std::vector<double> d_from(steps - 2), d_to(steps - 2);
  for (int k = 0; k + 2 < steps; ++k) {
    d_from[k] = (mean_from[k + 2] - mean_from[k]) / (2 * kEdgeCheckStepPx * used);
    d_to[k] = (mean_to[k + 2] - mean_to[k]) / (2 * kEdgeCheckStepPx * used);
  }
  const int line = half - 1;  // the derivative sample on the line given
  const int k_from =
      edge_check_peak(d_from, line - static_cast<int>(kEdgeCheckLinePx / kEdgeCheckStepPx),
                      line + static_cast<int>(kEdgeCheckLinePx / kEdgeCheckStepPx));
  if (k_from < 0) return out;
  out.measured = true;
  const double c_from = edge_check_centroid(d_from, k_from);
  const int reach = static_cast<int>(kEdgeCheckSearchPx / kEdgeCheckStepPx);
  const int c = static_cast<int>(std::lround(c_from));
  const int k_to = edge_check_peak(d_to, c - reach, c + reach);
  if (k_to < 0 || d_to[k_to] < kEdgeCheckMinStrength * d_from[k_from]) return out;
  out.found = true;
  out.offset_px = (edge_check_centroid(d_to, k_to) - c_from) * kEdgeCheckStepPx;
  return out;
}

}  // namespace labelpose
