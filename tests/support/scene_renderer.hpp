// SPDX-License-Identifier: Apache-2.0
// Synthetic stereo scenes of labelled boxes rendered through an exact calibration, with ground
// truth.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/label_pose.hpp"
#include "pipeline/reconstruction.hpp"
#include "pipeline/result.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose::testing {

/// A stereo rig and the depth range where labels are placed. The right camera centre sits at
/// about +baseline_mm along the left camera's x axis; both cameras share the focal length and
/// the distortion coefficients up to small per-camera differences (see calibration()).
struct RigGeometry {
  int width = 1280, height = 960;
  double focal_px = 1000;
  double baseline_mm = 50;  ///< right camera displaced along +x of the left camera
  double distance_min_mm = 1300, distance_max_mm = 1700;  ///< label centroid depth (z) range
  double k1 = -0.08, k2 = 0.02;  ///< radial distortion (slightly different per camera)
  static RigGeometry paper();    ///< 1280x960, f 1000, B 50, 1.3-1.7 m
  static RigGeometry close();    ///< 1280x960, f 1000, B 100, 0.7-1.0 m
  /// The exact calibration the scenes are rendered with: principal points off-centre, slightly
  /// different intrinsics and distortion per camera, a small rotation between the cameras.
  [[nodiscard]] StereoCalibration calibration() const;
  [[nodiscard]] Status validate() const;
};

/// What a random scene contains and how it is photographed.
struct SceneOptions {
  int min_labels = 10, max_labels = 20;
  double min_label_mm = 60, max_label_mm = 150;  ///< long side; aspect ratio 1.2-2.0
  double max_tilt_deg = 45;           ///< label normal within this angle of the camera axis
  double cut_corner_fraction = 0.15;  ///< share of labels with one corner cut off
  double occluded_fraction = 0.1;     ///< share of labels partly hidden by another, closer box
  double noise_sigma = 2.5;           ///< grey levels, independent per camera and pixel
  double blur_sigma_left = 0.6, blur_sigma_right = 0.8;  ///< optical blur, px
  double gain_right = 1.08, offset_right = -4;           ///< photometric difference right vs left
  bool allow_border_labels = true;                       ///< some labels cut by the image border
  /// 0: the noise is drawn from the scene seed. Otherwise from this seed, the layout unchanged:
  /// the same scene photographed again (repeatability runs).
  std::uint64_t noise_seed = 0;
  [[nodiscard]] Status validate() const;
};

/// Ground truth of one label, in the left camera frame.
struct TruthLabel {
  /// centroid_mm, x/y/z axes (x long, y short, z toward camera), corners_mm (full rectangle:
  /// c0 = C - x L/2 - y S/2, c1 = C + x L/2 - y S/2, c2 = C + x L/2 + y S/2, c3 = C - x L/2 + y
  /// S/2), corners_left_px / corners_right_px (distorted pixels), long/short side, cut_corner.
  LabelPose pose;
  bool fully_visible =
      true;  ///< false: occluded or touching/outside the image border in either image
  /// Pixels of the label whose centre's ray meets something else first, per image: how much of
  /// it is hidden (a label with one hidden pixel is not fully visible).
  int occluded_px_left = 0;
  int occluded_px_right = 0;
  bool inside_images = true;  ///< its corners inside both images, clear of the border
  int cut_corner_index = -1;  ///< which of corners_mm is cut off, -1 none
  double cut_leg_mm = 0;      ///< length of each chamfer leg along the label sides (0: no cut)
};

/// The plane a truth label lies on, as the pipeline writes planes (left camera frame, normal
/// toward the camera).
inline Plane plane_of(const TruthLabel& t) {
  Plane p;
  p.normal = t.pose.z_axis;
  p.offset_mm = -t.pose.z_axis.dot(t.pose.centroid_mm);
  return p;
}

/// One rendered stereo pair and everything that was used to make it.
struct Scene {
  StereoCalibration calib;
  cv::Mat left, right;  ///< CV_8UC1 rendered images
  std::vector<TruthLabel> labels;
  RigGeometry rig;
  SceneOptions options;
};

/// A random scene; the same (rig, options, seed) always gives the same images and truth.
/// On invalid options it returns a scene without images (left.empty()).
Scene render_scene(const RigGeometry& rig, const SceneOptions& options, std::uint64_t seed);

/// For unit tests: explicit labels (pose + size + cut corner), each on its own box (a margin of
/// cardboard around it); photometry, noise and background as options say. No random labels and
/// no random occluders are added: a closer LabelSpec whose box overlaps another label occludes it.
struct LabelSpec {
  cv::Vec3d centroid_mm;           ///< left camera frame
  cv::Vec3d normal_toward_camera;  ///< need not be unit length
  double in_plane_deg;             ///< rotation of the long side about the normal
  double long_mm, short_mm;
  int cut_corner_index = -1;
};
Scene render_scene(const RigGeometry& rig, const SceneOptions& options,
                   const std::vector<LabelSpec>& labels, std::uint64_t seed);

}  // namespace labelpose::testing
