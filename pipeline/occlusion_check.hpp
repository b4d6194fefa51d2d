// SPDX-License-Identifier: Apache-2.0
// Does something in front of a label hide part of it? Both images compared through its plane.
#pragma once

#include <array>
#include <opencv2/core.hpp>

#include "pipeline/pixel_rays.hpp"
#include "pipeline/reconstruction.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// How well the left image of a label, carried into the right image through its plane, agrees
/// with what the right camera sees there, per quarter of the label (quarter k holds corner k).
/// Where an object in front of the label hides part of it, it hides a different part in each
/// camera (it is closer, so its disparity is larger): there the two images disagree by the
/// contrast between the object and the label. Where the label is seen by both, they agree to
/// within the image noise, whatever its outline looked like to the edge refiner.
struct OcclusionCheck {
  bool ok = false;  ///< false: too few pixels of the label in both images to say
  /// Per quarter: share of its pixels whose grey levels disagree (right vs gain * left + offset)
  /// by more than the threshold.
  std::array<double, 4> disagreeing{};
  double worst = 0;  ///< the largest of `disagreeing`
  /// Along the outline (the band from 0.5 px inside it to 2.5 px, which the quarters leave out):
  /// the most band pixels within 12 px of outline length that disagree by more than 1.25 times
  /// the quarters' bar (or 5 times the band's own robust spread, if more, times 1.25). A box
  /// that clips a corner or a side hides a sliver there only.
  int outline_disagreeing = 0;
  double noise_grey = 0;  ///< robust spread of the residual over the whole label
  int pixels = 0;         ///< label pixels compared (those its quincunx samples stand for)
};

/// `corners_left_px`: the label's four corners in the left image (distorted pixels, in order
/// around the outline); `plane` in the left camera frame. Pixels within `inset_px` of the
/// outline are left out: the outline's edge is where blur and sub-pixel error show first.
/// `left_rays` (optional) must be for the left image's size.
OcclusionCheck check_occlusion(const cv::Mat& left_gray, const cv::Mat& right_gray,
                               const StereoCalibration& calib,
                               const std::array<cv::Point2d, 4>& corners_left_px,
                               const Plane& plane, double threshold_grey, double inset_px = 2.0,
                               const PixelRays* left_rays = nullptr);

}  // namespace labelpose
