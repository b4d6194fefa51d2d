// SPDX-License-Identifier: Apache-2.0
#include "pipeline/lens_distortion.hpp"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <string>

namespace labelpose {

cv::TermCriteria precise_undistort_criteria() {
  return cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 1e-10);
}

Result<LensDistortion> LensDistortion::from(const cv::Mat& dist, const char* key) {
  if (dist.empty()) return LensDistortion{};  // no distortion, as OpenCV reads an empty vector
  cv::Mat d;
  dist.convertTo(d, CV_64F);
  d = d.reshape(1, 1);
  const int n = d.cols;
  if (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)
    return Error{std::string(key) + " must have 4, 5, 8, 12 or 14 entries"};
  for (int i = 8; i < n; ++i)
    if (d.at<double>(i) != 0)
      return Error{std::string(key) + " thin-prism/tilt terms are not supported (must be 0)"};
  LensDistortion out;
  const double* p = d.ptr<double>();
  out.k1 = p[0];
  out.k2 = p[1];
  out.p1 = p[2];
  out.p2 = p[3];
  if (n >= 5) out.k3 = p[4];
  if (n >= 8) {
    out.k4 = p[5];
    out.k5 = p[6];
    out.k6 = p[7];
  }
  return out;
}

namespace {

constexpr int kMaxNewtonSteps = 12;
// A Newton step this small (normalised units) leaves an error of about its square times the
// model's curvature over its slope (of order 1 for any lens): at the rounding limit.
constexpr double kLastStep = 1e-8;

// Newton's method for the (x, y) that `d` distorts onto (xd, yd), starting from (xd, yd) itself.
// False where it does not converge within kMaxNewtonSteps, or leaves the region where the
// model is one-to-one (its Jacobian's determinant not positive).
bool invert(const LensDistortion& d, double xd, double yd, double& x, double& y) {
  x = xd;
  y = yd;
  for (int step = 0; step < kMaxNewtonSteps; ++step) {
    double fx = 0, fy = 0, J[4];
    d.apply(x, y, fx, fy, J);
    const double ex = fx - xd, ey = fy - yd;
    const double det = J[0] * J[3] - J[1] * J[2];
    if (!(det > 0)) return false;
    const double inv_det = 1.0 / det;
    const double dx = (J[3] * ex - J[1] * ey) * inv_det, dy = (J[0] * ey - J[2] * ex) * inv_det;
    x -= dx;
    y -= dy;
    if (std::abs(dx) < kLastStep && std::abs(dy) < kLastStep) return std::isfinite(x + y);
  }
  return false;
}

}  // namespace

void undistort_points_precise(const std::vector<cv::Point2d>& px, const cv::Matx33d& M,
                              const cv::Mat& dist, std::vector<cv::Point2d>& out) {
  out.resize(px.size());
  if (px.empty()) return;
  const auto model = LensDistortion::from(dist, "distortion");
  if (!model) {
    cv::undistortPoints(px, out, M, dist, cv::noArray(), cv::noArray(),
                        precise_undistort_criteria());
    return;
  }
  // As cv::undistortPoints: fx, fy, cx, cy of M (calibrations from OpenCV have no skew).
  const double fx = M(0, 0), fy = M(1, 1), cx = M(0, 2), cy = M(1, 2);
  std::vector<cv::Point2d> rest;
  std::vector<size_t> rest_index;
  for (size_t i = 0; i < px.size(); ++i) {
    double x = 0, y = 0;
    if (invert(*model, (px[i].x - cx) / fx, (px[i].y - cy) / fy, x, y)) {
      out[i] = cv::Point2d(x, y);
    } else {
      rest.push_back(px[i]);
      rest_index.push_back(i);
    }
  }
  if (rest.empty()) return;
  std::vector<cv::Point2d> norm;
  cv::undistortPoints(rest, norm, M, dist, cv::noArray(), cv::noArray(),
                      precise_undistort_criteria());
  for (size_t k = 0; k < rest.size(); ++k) out[rest_index[k]] = norm[k];
}

}  // namespace labelpose
