// SPDX-License-Identifier: Apache-2.0
// Direct photometric plane refinement (stub: returns the initial plane unchanged).
#include "pipeline/photometric_refiner.hpp"

#include <cmath>

namespace labelpose {

PlaneInLeft plane_from_point_normal(const cv::Vec3d& point_mm, const cv::Vec3d& normal) {
  cv::Vec3d n = normal / cv::norm(normal);
  if (n.dot(point_mm) > 0) n = -n;
  return PlaneInLeft{n, -n.dot(point_mm)};
}

bool intersect_ray(const PlaneInLeft& plane, const cv::Point2d& normalised, cv::Vec3d& point_mm) {
  const cv::Vec3d ray(normalised.x, normalised.y, 1.0);
  const double denom = plane.normal.dot(ray);
  if (std::abs(denom) < 1e-9) return false;
  const double z = -plane.distance_mm / denom;
  if (!(z > 0)) return false;
  point_mm = ray * z;
  return true;
}

Status PhotometricRefinerOptions::validate() const {
  if (levels < 1 || levels > 6) return Status::Fail("photometric_refiner.levels must be in 1..6");
  if (max_iterations < 1) return Status::Fail("photometric_refiner.max_iterations must be >= 1");
  if (!(ring_px >= 0)) return Status::Fail("photometric_refiner.ring_px must be >= 0");
  if (!(presmooth_sigma >= 0))
    return Status::Fail("photometric_refiner.presmooth_sigma must be >= 0");
  if (!(huber_k > 0)) return Status::Fail("photometric_refiner.huber_k must be > 0");
  if (saturation_grey < 1 || saturation_grey > 256)
    return Status::Fail("photometric_refiner.saturation_grey must be in 1..256");
  if (!(max_depth_change_mm > 0))
    return Status::Fail("photometric_refiner.max_depth_change_mm must be > 0");
  if (!(max_normal_change_deg > 0))
    return Status::Fail("photometric_refiner.max_normal_change_deg must be > 0");
  if (!(max_rms_grey > 0)) return Status::Fail("photometric_refiner.max_rms_grey must be > 0");
  if (min_pixels < 10) return Status::Fail("photometric_refiner.min_pixels must be >= 10");
  return Status::Ok();
}

PlaneRefinement refine_plane_photometric(
    const cv::Mat& /*left_gray*/, const cv::Mat& /*right_gray*/, const StereoCalibration& /*calib*/,
    const std::array<cv::Point2d, 4>& /*label_corners_left_px*/, const PlaneInLeft& initial,
    const PhotometricRefinerOptions& /*options*/) {
  PlaneRefinement out;
  out.plane = initial;
  out.ok = true;
  out.message = "stub: plane unchanged";
  return out;
}

}  // namespace labelpose
