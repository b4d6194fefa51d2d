// SPDX-License-Identifier: Apache-2.0
// Does a straight edge of a label's outline lie on the label's plane, or is it the edge of
// something in front of the label? The edge compared in both images through the plane.
#pragma once

#include <array>
#include <opencv2/core.hpp>

#include "pipeline/reconstruction.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// An edge of the label (its outline, a chamfer) lies on the label's plane: carried through it
/// into the other image, it lands where the other camera sees it. The straight edge of a box
/// lying over the label is closer to the cameras, so its disparity is larger than the plane's:
/// carried the same way, it lands off the edge the other camera sees, by that disparity
/// difference across the edge (a box 60 mm closer: about 8 px at 0.85 m with a 100 mm baseline,
/// 1.3 px at 1.5 m with 50 mm). Only the part of that difference across the edge shows: an edge
/// along the epipolar lines shows none, and no stereo test can tell it from the label's own.
struct EdgeOnPlane {
  bool measured = false;  ///< false: too short an edge, or too little of it inside both images
  /// The other image has an edge of the same polarity within 3 px of where the plane
  /// puts this image's, at least half as strong (both measured on the mean profile across it).
  bool found = false;
  /// Across the edge (px of the image it was found in): where the other image's edge is, less
  /// where this image's is, both along the same profiles carried through the plane.
  double offset_px = 0;
};

/// `edge_px`: the edge's two ends in the image it was found in (raw pixels), `inside_px` a point
/// of the label (its centroid) in that image: grey rises toward it across the edge (paper on
/// darker cardboard). `plane` in the left camera frame. `from_left`: the edge was found in the
/// left image (`from_gray`), the other is the right.
EdgeOnPlane check_edge_on_plane(const cv::Mat& from_gray, const cv::Mat& to_gray,
                                const StereoCalibration& calib, bool from_left,
                                const std::array<cv::Point2d, 2>& edge_px,
                                const cv::Point2d& inside_px, const Plane& plane);

}  // namespace labelpose
