// SPDX-License-Identifier: Apache-2.0
// A minimal exact stereo rendering of one textured label on a textured box top, for the refiner
// tests.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "pipeline/photometric_refiner.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace refine_test {

struct LabelSceneSpec {
  double baseline_mm = 50;
  cv::Vec3d centre_mm{220, -140, 1500};
  double tilt_deg = 30;       ///< angle between the label normal and the optical axis
  double tilt_axis_deg = 35;  ///< direction of the tilt axis in the image plane
  double in_plane_deg = 12;   ///< rotation of the long side about the normal
  double long_mm = 100, short_mm = 60;
  double noise_sigma = 2.0;
  double blur_left_px = 0.6, blur_right_px = 0.8;
  double gain_right = 1.08, offset_right = -4;
  int supersample = 8;   ///< rays per pixel along each axis (pixel integration)
  double texture = 1.0;  ///< scale of all texture contrast (0: plain label on plain cardboard)
  /// Cardboard around the label on its plane (mm past each side); beyond it, rays go on to a
  /// textured surface `behind_mm` farther away (the floor, another box). 0: the box top has no
  /// end.
  double box_margin_mm = 0;
  double behind_mm = 150;
  std::uint64_t seed = 1;
};

struct LabelScene {
  labelpose::StereoCalibration calib;
  cv::Mat left, right;
  labelpose::PlaneInLeft plane;
  cv::Vec3d centre_mm, x_axis, y_axis, normal;
  std::array<cv::Vec3d, 4> corners_mm;
  std::array<cv::Point2d, 4> corners_left_px, corners_right_px;
};

inline labelpose::StereoCalibration test_calibration(double baseline_mm) {
  labelpose::StereoCalibration c;
  c.M1 = cv::Matx33d(1000, 0, 642.5, 0, 1000.5, 478.0, 0, 0, 1);
  c.M2 = cv::Matx33d(1002, 0, 636.0, 0, 1001.5, 483.5, 0, 0, 1);
  c.D1 = (cv::Mat_<double>(1, 5) << -0.08, 0.02, 0.0002, -0.0001, 0);
  c.D2 = (cv::Mat_<double>(1, 5) << -0.077, 0.018, -0.0001, 0.0002, 0);
  cv::Matx33d R;
  cv::Rodrigues(cv::Vec3d(0.002, -0.006, 0.001), R);
  c.R = R;
  // The right camera centre sits at +baseline along the left x axis: T = -R * centre.
  c.T = -(R * cv::Vec3d(baseline_mm, 0.3, -0.2));
  c.image_width = 1280;
  c.image_height = 960;
  return c;
}

// Smooth value noise in [0, 1] on a lattice of `cell` units, deterministic per seed.
inline double value_noise(double u, double v, double cell, std::uint64_t seed) {
  auto hash = [seed](std::int64_t i, std::int64_t j) {
    std::uint64_t h = seed * 0x9E3779B97F4A7C15ull ^
                      (static_cast<std::uint64_t>(i) * 0xBF58476D1CE4E5B9ull) ^
                      (static_cast<std::uint64_t>(j) * 0x94D049BB133111EBull);
    h ^= h >> 31;
    h *= 0xD6E8FEB86659FD93ull;
    h ^= h >> 32;
    return static_cast<double>(h & 0xFFFFFF) / static_cast<double>(0xFFFFFF);
  };
  const double x = u / cell, y = v / cell;
  const auto i = static_cast<std::int64_t>(std::floor(x)),
             j = static_cast<std::int64_t>(std::floor(y));
  double fx = x - std::floor(x), fy = y - std::floor(y);
  fx = fx * fx * (3 - 2 * fx);
  fy = fy * fy * (3 - 2 * fy);
  return (1 - fy) * ((1 - fx) * hash(i, j) + fx * hash(i + 1, j)) +
         fy * ((1 - fx) * hash(i, j + 1) + fx * hash(i + 1, j + 1));
}

// Grey level of the plane at in-plane coordinates (mm, origin at the label centre).
inline double plane_texture(double u, double v, double half_long, double half_short, double texture,
                            std::uint64_t seed) {
  if (std::abs(u) <= half_long && std::abs(v) <= half_short) {
    // Label: light paper with printed dark blocks (bar-code and text-like structure).
    double g = 205 + texture * 15 * value_noise(u, v, 6, seed + 11);
    const double print = value_noise(u, v, 2.5, seed + 12);
    if (std::abs(u) < half_long - 5 && std::abs(v) < half_short - 5 && print > 0.55)
      g -= texture * 120 * std::min(1.0, (print - 0.55) * 8);
    return g;
  }
  // Cardboard: darker, low-contrast fibres.
  return 105 +
         texture * (25 * value_noise(u, v, 4, seed + 21) + 10 * value_noise(u, v, 1.5, seed + 22));
}

// Renders one camera: for every pixel of the region, 4x4 rays are intersected with the plane.
inline cv::Mat render_camera(const cv::Matx33d& K, const cv::Mat& D,
                             const cv::Matx33d& cam_from_left, const cv::Vec3d& cam_centre_in_left,
                             const LabelScene& s, const LabelSceneSpec& spec, const cv::Rect& roi,
                             double blur, double gain, double offset, std::uint64_t noise_seed) {
  const int kSub = spec.supersample;
  std::vector<cv::Point2d> px;
  px.reserve(static_cast<size_t>(roi.area()) * kSub * kSub);
  for (int y = roi.y; y < roi.y + roi.height; ++y)
    for (int x = roi.x; x < roi.x + roi.width; ++x)
      for (int j = 0; j < kSub; ++j)
        for (int i = 0; i < kSub; ++i)
          px.emplace_back(x + (i + 0.5) / kSub - 0.5, y + (j + 0.5) / kSub - 0.5);
  std::vector<cv::Point2d> nrm;
  cv::undistortPoints(
      px, nrm, K, D, cv::noArray(), cv::noArray(),
      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-14));
  cv::Mat fimg(960, 1280, CV_64F, cv::Scalar(120));
  const cv::Matx33d left_from_cam = cam_from_left.t();
  size_t idx = 0;
  for (int y = roi.y; y < roi.y + roi.height; ++y)
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      double acc = 0;
      for (int k = 0; k < kSub * kSub; ++k, ++idx) {
        const cv::Vec3d dir = left_from_cam * cv::Vec3d(nrm[idx].x, nrm[idx].y, 1.0);
        // Plane: normal . X = -distance; X = centre + t * dir.
        const double t = -(s.plane.distance_mm + s.plane.normal.dot(cam_centre_in_left)) /
                         s.plane.normal.dot(dir);
        const cv::Vec3d X = cam_centre_in_left + t * dir - s.centre_mm;
        const double u = X.dot(s.x_axis), v = X.dot(s.y_axis);
        if (spec.box_margin_mm > 0 && (std::abs(u) > spec.long_mm / 2 + spec.box_margin_mm ||
                                       std::abs(v) > spec.short_mm / 2 + spec.box_margin_mm)) {
          // Past the box's edge: a surface parallel to the image, behind_mm behind the label.
          const double z = s.centre_mm[2] + spec.behind_mm;
          const cv::Vec3d B = cam_centre_in_left + ((z - cam_centre_in_left[2]) / dir[2]) * dir;
          acc += 60 + 140 * value_noise(B[0], B[1], 3, spec.seed + 31);
          continue;
        }
        acc += plane_texture(u, v, spec.long_mm / 2, spec.short_mm / 2, spec.texture, spec.seed);
      }
      fimg.at<double>(y, x) = acc / (kSub * kSub);
    }
  if (blur > 0) cv::GaussianBlur(fimg, fimg, cv::Size(0, 0), blur);
  cv::Mat noise(fimg.size(), CV_64F);
  cv::RNG rng(noise_seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, spec.noise_sigma);
  cv::Mat out;
  cv::Mat(fimg * gain + offset + noise).convertTo(out, CV_8U);
  return out;
}

inline cv::Rect projected_roi(const std::vector<cv::Point3d>& pts_in_cam, const cv::Matx33d& K,
                              const cv::Mat& D) {
  std::vector<cv::Point2d> px;
  cv::projectPoints(pts_in_cam, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, px);
  cv::Rect2d box = cv::boundingRect(std::vector<cv::Point2f>(px.begin(), px.end()));
  cv::Rect roi(static_cast<int>(box.x) - 30, static_cast<int>(box.y) - 30,
               static_cast<int>(box.width) + 60, static_cast<int>(box.height) + 60);
  return roi & cv::Rect(0, 0, 1280, 960);
}

inline LabelScene render_label_scene(const LabelSceneSpec& spec) {
  LabelScene s;
  s.calib = test_calibration(spec.baseline_mm);
  s.centre_mm = spec.centre_mm;
  // Normal toward the camera: start from -z, tilt about an axis in the image plane.
  const double ta = spec.tilt_axis_deg * CV_PI / 180, tilt = spec.tilt_deg * CV_PI / 180;
  cv::Matx33d Rt;
  cv::Rodrigues(cv::Vec3d(std::cos(ta), std::sin(ta), 0) * tilt, Rt);
  s.normal = Rt * cv::Vec3d(0, 0, -1);
  cv::Vec3d x0 = Rt * cv::Vec3d(1, 0, 0);
  cv::Matx33d Rn;
  cv::Rodrigues(s.normal * (spec.in_plane_deg * CV_PI / 180), Rn);
  s.x_axis = Rn * x0;
  s.y_axis = s.normal.cross(s.x_axis);
  s.plane = labelpose::plane_from_point_normal(s.centre_mm, s.normal);
  const double hl = spec.long_mm / 2, hs = spec.short_mm / 2;
  s.corners_mm = {
      s.centre_mm - hl * s.x_axis - hs * s.y_axis, s.centre_mm + hl * s.x_axis - hs * s.y_axis,
      s.centre_mm + hl * s.x_axis + hs * s.y_axis, s.centre_mm - hl * s.x_axis + hs * s.y_axis};
  std::vector<cv::Point3d> corners_left, corners_right, wide_left, wide_right;
  for (int i = 0; i < 4; ++i) {
    corners_left.emplace_back(s.corners_mm[i]);
    const cv::Vec3d r = s.calib.R * s.corners_mm[i] + s.calib.T;
    corners_right.emplace_back(r);
    const cv::Vec3d w = s.centre_mm + 1.5 * (s.corners_mm[i] - s.centre_mm);
    wide_left.emplace_back(w);
    wide_right.emplace_back(s.calib.R * w + s.calib.T);
  }
  std::vector<cv::Point2d> pl, pr;
  cv::projectPoints(corners_left, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), s.calib.M1, s.calib.D1,
                    pl);
  cv::projectPoints(corners_right, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), s.calib.M2, s.calib.D2,
                    pr);
  for (int i = 0; i < 4; ++i) {
    s.corners_left_px[i] = pl[i];
    s.corners_right_px[i] = pr[i];
  }
  const cv::Rect roi_l = projected_roi(wide_left, s.calib.M1, s.calib.D1);
  const cv::Rect roi_r = projected_roi(wide_right, s.calib.M2, s.calib.D2);
  s.left = render_camera(s.calib.M1, s.calib.D1, cv::Matx33d::eye(), cv::Vec3d(0, 0, 0), s, spec,
                         roi_l, spec.blur_left_px, 1.0, 0.0, spec.seed * 2 + 1);
  s.right = render_camera(s.calib.M2, s.calib.D2, s.calib.R, s.calib.right_centre_in_left(), s,
                          spec, roi_r, spec.blur_right_px, spec.gain_right, spec.offset_right,
                          spec.seed * 2 + 2);
  return s;
}

}  // namespace refine_test
