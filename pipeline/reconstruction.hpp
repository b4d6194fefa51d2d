// SPDX-License-Identifier: Apache-2.0
// Stage 3 and 4: triangulation, robust plane fit, and the label pose from plane and corners.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/label_pose.hpp"
#include "pipeline/pipeline_options.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// Midpoint triangulation of undistorted normalised left/right coordinates (x/z, y/z); the point
/// is in the left camera frame (mm). Returns false for rays that do not meet in front.
bool triangulate_midpoint(const StereoCalibration& calib, const cv::Point2d& left_normalised,
                          const cv::Point2d& right_normalised, cv::Vec3d& point_in_left_mm);

/// A plane  normal . X + offset_mm = 0  in the left camera frame, normal a unit vector pointing
/// toward the camera (normal . X < 0 for points in front of the camera).
struct Plane {
  cv::Vec3d normal{0, 0, -1};
  double offset_mm = 0;
  [[nodiscard]] double distance(const cv::Vec3d& p) const { return normal.dot(p) + offset_mm; }
};

struct PlaneFit {
  bool ok = false;
  Plane plane;
  int points = 0;
  int inliers = 0;
  double rms_mm = 0;  ///< RMS distance of the inliers from the plane
};

/// Weighted least-squares plane (SVD of the weighted scatter). Weights may be empty (all 1).
PlaneFit fit_plane_lsq(const std::vector<cv::Vec3d>& points, const std::vector<double>& weights);

/// RANSAC over 3-point planes with a threshold of `threshold_mm`, then a least-squares refit of
/// the inliers. Deterministic (fixed seed). Normal flipped toward the camera.
PlaneFit fit_plane_robust(const std::vector<cv::Vec3d>& points, double threshold_mm,
                          int iterations);

/// Expected depth noise (mm) of a stereo point at depth z_mm for a disparity noise of sigma_px.
double depth_sigma_mm(const StereoCalibration& calib, double z_mm, double sigma_px);

/// Intersects the left camera ray through normalised coords with the plane.
bool ray_plane(const Plane& plane, const cv::Point2d& normalised, cv::Vec3d& point_mm);

/// Carries points of one image into the other through the plane: each point's ray (normalised
/// coords of the left camera when `left_to_right`, else of the right) meets the plane, and that
/// point is projected into the other camera, its distortion included. `out_px` holds the other
/// image's raw pixels, in the same order; false when a ray misses the plane in front.
bool transfer_through_plane(const StereoCalibration& calib, const Plane& plane,
                            const std::vector<cv::Point2d>& normalised, bool left_to_right,
                            std::vector<cv::Point2d>& out_px);

/// Stage 4: pose from the plane and the four left corners (normalised). X along the longer pair of
/// sides, Z = plane normal toward the camera, Y = Z × X; corners reordered so corners_mm[0] is at
/// (-x,-y), [1] (+x,-y), [2] (+x,+y), [3] (-x,+y) — `order` receives the permutation applied
/// (order[k] = input index of output corner k). False when a ray misses the plane.
bool pose_from_plane(const Plane& plane, const std::array<cv::Point2d, 4>& left_normalised,
                     LabelPose& pose, std::array<int, 4>& order);

}  // namespace labelpose
