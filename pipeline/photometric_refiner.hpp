// SPDX-License-Identifier: Apache-2.0
// Direct photometric refinement of a label plane: aligns the left label patch with the right image.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <string>

#include "pipeline/pixel_rays.hpp"
#include "pipeline/result.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// A plane in the left camera frame (mm): points X on it satisfy  normal . X = -distance_mm.
/// `normal` is a unit vector pointing toward the camera (like LabelPose::z_axis, so
/// normal . X < 0 on the plane) and distance_mm > 0 is the distance of the plane from the left
/// camera centre.
struct PlaneInLeft {
  cv::Vec3d normal{0, 0, -1};
  double distance_mm = 1000;
};

/// The plane through point_mm with the given normal (either sign; it is flipped toward the camera).
PlaneInLeft plane_from_point_normal(const cv::Vec3d& point_mm, const cv::Vec3d& normal);

/// Intersects the left camera ray through undistorted normalised coordinates (x/z, y/z) with the
/// plane. Returns false when the ray is (nearly) parallel to the plane or meets it behind the
/// camera.
bool intersect_ray(const PlaneInLeft& plane, const cv::Point2d& normalised, cv::Vec3d& point_mm);

struct PhotometricRefinerOptions {
  /// Pyramid levels of the label region (1 = full resolution only).
  int levels = 3;
  /// Gauss-Newton iterations per level at most.
  int max_iterations = 30;
  /// Width of the ring just outside the label outline that is included (px, full resolution).
  /// Ring pixels near another edge as strong as half the outline's (the box's edge where the
  /// label sits close to it) are left out.
  double ring_px = 6;
  /// Gaussian pre-smoothing of both images at the finest level (px); fights interpolation bias.
  /// From 0.7 px on, every level is sampled on a quincunx grid (every other pixel): after that
  /// smoothing the pixels between add little (docs/refinement.md).
  double presmooth_sigma = 1.0;
  /// With the quincunx grid, a label region (label and ring) of more pixels than this has its
  /// finest level sampled every second row and column instead (a quarter of the pixels): there
  /// the plane's pixel noise lies far under its other errors (docs/refinement.md).
  int quarter_grid_min_pixels = 4000;
  /// Estimate each camera's edge blur from the label outline and blur the sharper patch to match.
  bool estimate_blur = true;
  /// Model a linear gain gradient across the patch (vignetting, light fall-off) besides
  /// gain/offset.
  bool estimate_gain_gradient = true;
  /// Huber threshold on the intensity residual (grey levels).
  double huber_k = 10;
  /// Pixels at or above this grey level in either image are left out (clipping).
  int saturation_grey = 250;
  /// Results farther than this from the initial plane at the label centre fail (mm along the ray).
  double max_depth_change_mm = 60;
  /// Results whose normal turned more than this from the initial one fail (degrees). A start
  /// from a dozen features at 1.5 m with a 50 mm baseline (some 13 mm of depth noise each, over
  /// a label 30-40 mm across) is 10-15 degrees off at one sigma; at 25 the refinement was refused
  /// where it had converged to the pixel noise, and the label went out on its feature plane.
  /// The other checks hold a runaway: intensity RMS, depth change, the stereo corners.
  double max_normal_change_deg = 45;
  /// Results with a robust intensity RMS above this fail (grey levels).
  double max_rms_grey = 25;
  /// Results whose robust RMS exceeds this fraction of the left patch's grey-level spread fail
  /// (catches wrong correspondences on low-contrast labels, where max_rms_grey is too loose).
  double max_rms_fraction = 0.5;
  /// Minimum pixels inside the image in both cameras; fewer fail.
  int min_pixels = 200;
  [[nodiscard]] Status validate() const;
};

struct PlaneRefinement {
  bool ok = false;
  std::string message;
  PlaneInLeft plane;  ///< refined plane (the initial one when ok=false)
  double rms_grey = 0;
  int iterations = 0;           ///< total over all levels
  int pixels = 0;               ///< pixels used at the finest level (those its samples stand for)
  int samples = 0;              ///< samples taken of them (every pixel, half or a quarter)
  double gain = 1, offset = 0;  ///< right ~ gain * left + offset at convergence
  double blur_left_px = 0, blur_right_px = 0;  ///< estimated edge blur sigma (0: not estimated)
  double depth_change_mm = 0;  ///< refined minus initial depth at the label centre ray
  /// Covariance of the inverse-depth plane (a, b, c) with 1/Z = a*x + b*y + c in normalised left
  /// coordinates (units 1/mm), from the Gauss-Newton normal matrix. For diagnostics.
  cv::Matx33d plane_covariance = cv::Matx33d::zeros();
};

/// The two cameras' edge blur of a label's outline (px, as QuadRefinement::edge_blur_px), when the
/// caller's own edge refinement of the outline measured it; 0: not known.
struct OutlineBlur {
  double left_px = 0, right_px = 0;
};

/// Refines `initial` so the left image region inside label_corners_left_px (distorted pixels,
/// ordered around the polygon), widened by options.ring_px, maps photometrically onto the right
/// image through the plane-induced mapping. On failure ok=false, plane = initial. `left_rays`, when
/// given for the left image's size, supplies the left pixels' rays (the result is the same).
/// `known_blur`, with both blurs known, is used for options.estimate_blur instead of fitting the
/// outline's edges in both images once more.
PlaneRefinement refine_plane_photometric(const cv::Mat& left_gray, const cv::Mat& right_gray,
                                         const StereoCalibration& calib,
                                         const std::array<cv::Point2d, 4>& label_corners_left_px,
                                         const PlaneInLeft& initial,
                                         const PhotometricRefinerOptions& options,
                                         const PixelRays* left_rays = nullptr,
                                         OutlineBlur known_blur = {});

}  // namespace labelpose
