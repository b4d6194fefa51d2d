// SPDX-License-Identifier: Apache-2.0
// Sub-pixel refinement of a label's quadrilateral outline by fitting straight lines to all edge
// pixels.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <string>

#include "pipeline/result.hpp"

namespace labelpose {

/// A side whose edge_support is under this share is weak: occluded, out of the image, or fitted to
/// the wrong edge. The refiner tries a second fit for such a side; the pipeline drops outlines
/// that stay weak.
inline constexpr double kWeakSideSupport = 0.85;

struct EdgeRefinerOptions {
  /// Half-width of the search band across each approximate edge (px, full resolution).
  double search_px = 3.0;
  /// Profiles sampled per pixel of edge length (1 = one profile per pixel).
  int samples_per_px = 1;
  /// Minimum gradient magnitude (grey levels per px) for a profile to count as an edge point.
  double min_gradient = 8;
  /// Fraction of each edge's length skipped at both ends (corners are rounded by blur there).
  double corner_margin_fraction = 0.06;
  /// Robust line fit: profiles farther than this from the line are dropped (px).
  double outlier_px = 0.75;
  /// Minimum inlier edge points per side; fewer fail the refinement.
  int min_points_per_edge = 8;
  /// Refined corners farther than this from the input corners fail the refinement (px).
  double max_corner_shift_px = 8.0;
  /// An edge point within this distance of its side's fitted line supports the side (px):
  /// QuadRefinement::edge_support. A faint edge scatters its points more (pipeline.cpp).
  double support_px = 0.5;
  [[nodiscard]] Status validate() const;
};

struct QuadRefinement {
  bool ok = false;
  std::string message;
  /// Refined corners in distorted (raw image) pixel coordinates, same order as the input.
  std::array<cv::Point2d, 4> corners_px{};
  /// Same corners in undistorted normalised coordinates (x/z, y/z of the camera ray).
  std::array<cv::Point2d, 4> corners_normalised{};
  /// RMS distance of the inlier edge points from each fitted line (px), edge i = corners i..i+1.
  std::array<double, 4> edge_rms_px{};
  /// Inlier edge points over all four sides.
  int edge_points = 0;
  /// Per side: share of the profiles sampled whose edge lies within support_px of the fitted line
  /// (1 = the whole side is one straight edge; an occluded or out-of-image stretch lowers it).
  std::array<double, 4> edge_support{};
  /// Per side: the longest run of consecutive profiles in which no edge was found at all, as a
  /// share of the side's profiles. Something in front of the label hides a stretch of its
  /// outline in one piece; print next to the outline moves single points off the line.
  std::array<double, 4> edge_gap{};
  /// Edge blur: Gaussian sigma of the outline's mean edge profile (px, includes the pixel
  /// footprint and interpolation). Comparable between two cameras of similar pixel size.
  double edge_blur_px = 0;
};

/// Refines an approximate quadrilateral (distorted pixels, ordered around the polygon) against
/// the grey image of one camera. Works in undistorted coordinates internally, where label edges
/// are straight lines. On failure ok=false, the message says why and corners_px holds the input.
QuadRefinement refine_quad_edges(const cv::Mat& gray, const std::array<cv::Point2d, 4>& corners_px,
                                 const cv::Matx33d& camera_matrix, const cv::Mat& dist,
                                 const EdgeRefinerOptions& options);

}  // namespace labelpose
