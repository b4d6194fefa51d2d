// SPDX-License-Identifier: Apache-2.0
// Rotation conventions: Euler angles by hand (Eigen's eulerAngles() returns the first angle in
// [0, pi], not the ranges a robot pendant shows), quaternions and angle-axis through Eigen.
#include "pipeline/rotation_conventions.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

namespace labelpose {
namespace {

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

Eigen::Matrix3d to_eigen(const cv::Matx33d& R) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = R(r, c);
  return m;
}

cv::Matx33d from_eigen(const Eigen::Matrix3d& m) {
  cv::Matx33d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = m(r, c);
  return R;
}

// Wraps to (-180, 180] so that -180 and 180 print the same way.
double wrap_deg(double a) {
  double w = std::remainder(a, 360.0);
  if (w <= -180.0) w += 360.0;
  return w;
}

// R = Rz(z) Ry(y) Rx(x); returns {z, y, x} in degrees.
std::vector<double> zyx_from_matrix(const cv::Matx33d& R) {
  const double cos_y = std::hypot(R(0, 0), R(1, 0));
  const double y = std::atan2(-R(2, 0), cos_y);
  double z = 0, x = 0;
  // Below this the z and x axes coincide to 1e-10 rad: only z + x (or z - x) is observable.
  if (cos_y > 1e-10) {
    z = std::atan2(R(1, 0), R(0, 0));
    x = std::atan2(R(2, 1), R(2, 2));
  } else {
    // With x = 0 the second column is (-sin z, cos z, 0) for both signs of sin y.
    z = std::atan2(-R(0, 1), R(1, 1));
  }
  return {wrap_deg(z * kDegPerRad), y * kDegPerRad, wrap_deg(x * kDegPerRad)};
}

cv::Matx33d matrix_from_zyx(double z_deg, double y_deg, double x_deg) {
  const Eigen::Matrix3d m = (Eigen::AngleAxisd(z_deg / kDegPerRad, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(y_deg / kDegPerRad, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(x_deg / kDegPerRad, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  return from_eigen(m);
}

}  // namespace

Result<RotationConvention> parse_rotation_convention(std::string_view name) {
  for (auto c : {RotationConvention::kKukaABC, RotationConvention::kFanucWPR,
                 RotationConvention::kQuaternion, RotationConvention::kRotationVector}) {
    if (name == to_string(c)) return c;
  }
  return Error{"unknown rotation convention '" + std::string(name) +
               "' (expected kuka_abc, fanuc_wpr, quaternion or rotation_vector)"};
}

const char* to_string(RotationConvention convention) {
  switch (convention) {
    case RotationConvention::kKukaABC:
      return "kuka_abc";
    case RotationConvention::kFanucWPR:
      return "fanuc_wpr";
    case RotationConvention::kQuaternion:
      return "quaternion";
    case RotationConvention::kRotationVector:
      return "rotation_vector";
  }
  return "?";
}

int value_count(RotationConvention convention) {
  return convention == RotationConvention::kQuaternion ? 4 : 3;
}

std::vector<double> rotation_to_convention(const cv::Matx33d& R, RotationConvention convention) {
  switch (convention) {
    case RotationConvention::kKukaABC:
      return zyx_from_matrix(R);
    case RotationConvention::kFanucWPR: {
      const auto zyx = zyx_from_matrix(R);
      return {zyx[2], zyx[1], zyx[0]};
    }
    case RotationConvention::kQuaternion: {
      Eigen::Quaterniond q(to_eigen(R));
      q.normalize();
      if (q.w() < 0) q.coeffs() = -q.coeffs();
      return {q.w(), q.x(), q.y(), q.z()};
    }
    case RotationConvention::kRotationVector: {
      // Through the quaternion: angle = 2 atan2(|v|, w) stays accurate near 0 and near pi,
      // where reading the angle from the trace loses half the digits.
      Eigen::Quaterniond q(to_eigen(R));
      q.normalize();
      if (q.w() < 0) q.coeffs() = -q.coeffs();
      const double s = q.vec().norm();
      if (s < 1e-300) return {0.0, 0.0, 0.0};
      const double angle = 2.0 * std::atan2(s, q.w());
      const Eigen::Vector3d v = q.vec() * (angle / s);
      return {v.x(), v.y(), v.z()};
    }
  }
  return {};
}

Result<cv::Matx33d> convention_to_rotation(const std::vector<double>& values,
                                           RotationConvention convention) {
  if (static_cast<int>(values.size()) != value_count(convention)) {
    return Error{std::string(to_string(convention)) + ": expected " +
                 std::to_string(value_count(convention)) + " values, got " +
                 std::to_string(values.size())};
  }
  for (double v : values) {
    if (!std::isfinite(v)) return Error{std::string(to_string(convention)) + ": non-finite value"};
  }
  switch (convention) {
    case RotationConvention::kKukaABC:
      return matrix_from_zyx(values[0], values[1], values[2]);
    case RotationConvention::kFanucWPR:
      return matrix_from_zyx(values[2], values[1], values[0]);
    case RotationConvention::kQuaternion: {
      Eigen::Quaterniond q(values[0], values[1], values[2], values[3]);
      if (q.norm() < 1e-12) return Error{"quaternion: zero quaternion is not a rotation"};
      q.normalize();
      return from_eigen(q.toRotationMatrix());
    }
    case RotationConvention::kRotationVector: {
      const Eigen::Vector3d v(values[0], values[1], values[2]);
      const double angle = v.norm();
      if (angle < 1e-300) return cv::Matx33d::eye();
      return from_eigen(Eigen::AngleAxisd(angle, v / angle).toRotationMatrix());
    }
  }
  return Error{"unknown rotation convention"};
}

}  // namespace labelpose
