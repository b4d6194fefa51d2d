// SPDX-License-Identifier: Apache-2.0
// OpenCV's lens distortion model evaluated with its Jacobian, and inverted to machine precision.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "pipeline/result.hpp"

namespace labelpose {

/// The iteration cv::undistortPoints runs where sub-millipixel precision matters and
/// undistort_points_precise() hands a point to it: to 1e-10 in normalised coordinates.
cv::TermCriteria precise_undistort_criteria();

/// The OpenCV distortion model restricted to k1 k2 p1 p2 k3 k4 k5 k6: the thin-prism and tilt
/// terms of 12/14-coefficient models must be zero. Evaluated per pixel where cv::projectPoints'
/// per-call overhead would dominate.
struct LensDistortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0, k4 = 0, k5 = 0, k6 = 0;

  /// From a calibration's distortion vector (4, 5, 8, 12 or 14 entries; empty: none); `key` names
  /// it in the error (e.g. "D2").
  static Result<LensDistortion> from(const cv::Mat& dist, const char* key);

  /// Distorted normalised coordinates of (x, y) and their Jacobian (row-major d(xd, yd)/d(x, y)).
  /// Always inlined: the photometric refiner calls it for every sample of every iteration, and an
  /// out-of-line call there spills every live register.
  [[gnu::always_inline]] void apply(double x, double y, double& xd, double& yd, double J[4]) const {
    const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
    const double num = 1 + k1 * r2 + k2 * r4 + k3 * r6;
    const double den = 1 + k4 * r2 + k5 * r4 + k6 * r6;
    const double radial = num / den;
    const double dnum = k1 + 2 * k2 * r2 + 3 * k3 * r4;
    const double dden = k4 + 2 * k5 * r2 + 3 * k6 * r4;
    const double dradial = (dnum * den - num * dden) / (den * den);  // d radial / d r2
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
    J[0] = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x;
    J[1] = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y;
    J[2] = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y;
    J[3] = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x;
  }

  /// The raw pixel of undistorted normalised coordinates (x, y) through camera matrix M (its
  /// focal lengths and principal point, as cv::projectPoints takes them). For batches of a few
  /// points a call, where cv::projectPoints' checks and conversions cost more than its arithmetic.
  [[nodiscard]] cv::Point2d to_pixel(const cv::Matx33d& M, double x, double y) const {
    double xd, yd, J[4];
    apply(x, y, xd, yd, J);
    return {M(0, 0) * xd + M(0, 2), M(1, 1) * yd + M(1, 2)};
  }
};

/// The undistorted normalised coordinates (x/z, y/z) of the raw pixels `px` of a camera with
/// matrix `M` and distortion `dist`: for each, the point that the model distorts onto it.
///
/// Why not cv::undistortPoints alone: its fixed-point iteration converges slowly where the lens
/// bends strongly. With k1 = -0.28 (a wide lens) its default 5 iterations leave up to 0.39 px at
/// the image corners, and even 30 iterations to 1e-10 (precise_undistort_criteria) leave 5e-6 px
/// at k1 = -0.4, at about 175 ns a point. Newton's method with the model's Jacobian reaches the
/// rounding limit (about 1e-15) in two to five steps, several times faster. A point where it does
/// not converge, and every point of a model with thin-prism or tilt terms, is left to
/// cv::undistortPoints with precise_undistort_criteria().
void undistort_points_precise(const std::vector<cv::Point2d>& px, const cv::Matx33d& M,
                              const cv::Mat& dist, std::vector<cv::Point2d>& out);

}  // namespace labelpose
