// SPDX-License-Identifier: Apache-2.0
// Rotation matrix <-> KUKA ABC, Fanuc WPR, quaternion, rotation vector: round trips and
// singularities.
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <random>

#include "pipeline/rotation_conventions.hpp"

using labelpose::RotationConvention;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr RotationConvention kAll[] = {RotationConvention::kKukaABC, RotationConvention::kFanucWPR,
                                       RotationConvention::kQuaternion,
                                       RotationConvention::kRotationVector};

cv::Matx33d rot(int axis, double deg) {
  cv::Vec3d v(0, 0, 0);
  v[axis] = deg * kPi / 180.0;
  cv::Matx33d R;
  cv::Rodrigues(v, R);
  return R;
}

double matrix_error(const cv::Matx33d& a, const cv::Matx33d& b) {
  return cv::norm(a - b, cv::NORM_INF);
}

cv::Matx33d to_matrix(const std::vector<double>& v, RotationConvention c) {
  auto r = labelpose::convention_to_rotation(v, c);
  REQUIRE(r.ok());
  return *r;
}

}  // namespace

TEST_CASE("rotation convention names parse and print") {
  for (auto c : kAll) {
    auto parsed = labelpose::parse_rotation_convention(labelpose::to_string(c));
    REQUIRE(parsed.ok());
    CHECK(*parsed == c);
  }
  auto bad = labelpose::parse_rotation_convention("kuka");
  REQUIRE_FALSE(bad.ok());
  CHECK_THAT(bad.error(), Catch::Contains("kuka_abc"));
}

TEST_CASE("KUKA ABC is intrinsic Z-Y'-X'' and Fanuc WPR is fixed X-Y-Z") {
  const double a = 30, b = -20, c = 75;
  const cv::Matx33d expected = rot(2, a) * rot(1, b) * rot(0, c);
  CHECK(matrix_error(to_matrix({a, b, c}, RotationConvention::kKukaABC), expected) < 1e-12);
  // Fixed axes x then y then z compose right to left: Rz(R) Ry(P) Rx(W).
  const double w = 10, p = 40, r = -120;
  const cv::Matx33d expected_wpr = rot(2, r) * rot(1, p) * rot(0, w);
  CHECK(matrix_error(to_matrix({w, p, r}, RotationConvention::kFanucWPR), expected_wpr) < 1e-12);

  const auto abc = labelpose::rotation_to_convention(expected, RotationConvention::kKukaABC);
  REQUIRE(abc.size() == 3);
  CHECK(abc[0] == Approx(a).margin(1e-9));
  CHECK(abc[1] == Approx(b).margin(1e-9));
  CHECK(abc[2] == Approx(c).margin(1e-9));
  const auto wpr = labelpose::rotation_to_convention(expected_wpr, RotationConvention::kFanucWPR);
  REQUIRE(wpr.size() == 3);
  CHECK(wpr[0] == Approx(w).margin(1e-9));
  CHECK(wpr[1] == Approx(p).margin(1e-9));
  CHECK(wpr[2] == Approx(r).margin(1e-9));
}

TEST_CASE("quaternion is w first and rotation vector is axis times radians") {
  const cv::Matx33d R = rot(2, 90);
  const auto q = labelpose::rotation_to_convention(R, RotationConvention::kQuaternion);
  REQUIRE(q.size() == 4);
  CHECK(q[0] == Approx(std::sqrt(0.5)));
  CHECK(q[1] == Approx(0).margin(1e-12));
  CHECK(q[2] == Approx(0).margin(1e-12));
  CHECK(q[3] == Approx(std::sqrt(0.5)));
  const auto v = labelpose::rotation_to_convention(R, RotationConvention::kRotationVector);
  REQUIRE(v.size() == 3);
  CHECK(v[2] == Approx(kPi / 2));
  CHECK(std::abs(v[0]) + std::abs(v[1]) < 1e-12);
  // A non-unit quaternion is normalised, a zero one refused.
  CHECK(matrix_error(to_matrix({2 * q[0], 0, 0, 2 * q[3]}, RotationConvention::kQuaternion), R) <
        1e-12);
  CHECK_FALSE(
      labelpose::convention_to_rotation({0, 0, 0, 0}, RotationConvention::kQuaternion).ok());
}

TEST_CASE("random rotations round-trip through every convention") {
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < 2000; ++i) {
    cv::Vec3d axis(n(rng), n(rng), n(rng));
    axis /= cv::norm(axis);
    const double angle = std::uniform_real_distribution<double>(0, kPi)(rng);
    cv::Matx33d R;
    cv::Rodrigues(cv::Vec3d(axis * angle), R);
    for (auto c : kAll) {
      const auto values = labelpose::rotation_to_convention(R, c);
      REQUIRE(static_cast<int>(values.size()) == labelpose::value_count(c));
      INFO(labelpose::to_string(c) << " sample " << i);
      CHECK(matrix_error(to_matrix(values, c), R) < 1e-12);
      // Values -> matrix -> values is the identity away from the singularities.
      if (c == RotationConvention::kKukaABC || c == RotationConvention::kFanucWPR) {
        CHECK(std::abs(values[1]) <= 90.0);
        const auto again = labelpose::rotation_to_convention(to_matrix(values, c), c);
        for (int k = 0; k < 3; ++k) CHECK(again[k] == Approx(values[k]).margin(1e-7));
      }
    }
  }
}

TEST_CASE("Euler conventions at and near the gimbal lock (B, P = +-90 deg)") {
  for (double middle : {90.0, -90.0, 90.0 - 1e-7, -90.0 + 1e-7, 89.999, -89.999}) {
    for (double first : {-170.0, -30.0, 0.0, 45.0, 179.0}) {
      const double third = 20.0;
      INFO("middle " << middle << " first " << first);
      const cv::Matx33d kuka = rot(2, first) * rot(1, middle) * rot(0, third);
      const auto abc = labelpose::rotation_to_convention(kuka, RotationConvention::kKukaABC);
      CHECK(abc[1] == Approx(middle).margin(1e-6));
      CHECK(matrix_error(to_matrix(abc, RotationConvention::kKukaABC), kuka) < 1e-9);

      const cv::Matx33d fanuc = rot(2, third) * rot(1, middle) * rot(0, first);
      const auto wpr = labelpose::rotation_to_convention(fanuc, RotationConvention::kFanucWPR);
      CHECK(wpr[1] == Approx(middle).margin(1e-6));
      CHECK(matrix_error(to_matrix(wpr, RotationConvention::kFanucWPR), fanuc) < 1e-9);
    }
  }
  // Exactly at the lock the last intrinsic angle is reported as 0.
  const auto abc = labelpose::rotation_to_convention(rot(2, 30) * rot(1, 90) * rot(0, 50),
                                                     RotationConvention::kKukaABC);
  CHECK(abc[2] == Approx(0).margin(1e-9));
  CHECK(abc[0] == Approx(-20).margin(1e-9));  // only A - C is observable at B = +90
}

TEST_CASE("quaternion and rotation vector at and near 180 degrees") {
  for (double eps : {0.0, 1e-9, 1e-6, 1e-3}) {
    for (const cv::Vec3d& axis : {cv::Vec3d(1, 0, 0), cv::Vec3d(0, 1, 0), cv::Vec3d(0, 0, 1),
                                  cv::Vec3d(1, 2, -3) / std::sqrt(14.0)}) {
      const double angle = kPi - eps;
      cv::Matx33d R;
      cv::Rodrigues(cv::Vec3d(axis * angle), R);
      INFO("eps " << eps << " axis " << axis);
      const auto v = labelpose::rotation_to_convention(R, RotationConvention::kRotationVector);
      CHECK(cv::norm(cv::Vec3d(v[0], v[1], v[2])) == Approx(angle).margin(1e-9));
      CHECK(matrix_error(to_matrix(v, RotationConvention::kRotationVector), R) < 1e-12);
      const auto q = labelpose::rotation_to_convention(R, RotationConvention::kQuaternion);
      CHECK(q[0] >= 0);
      CHECK(matrix_error(to_matrix(q, RotationConvention::kQuaternion), R) < 1e-12);
    }
  }
  // Identity and tiny angles.
  const auto v0 =
      labelpose::rotation_to_convention(cv::Matx33d::eye(), RotationConvention::kRotationVector);
  CHECK(cv::norm(cv::Vec3d(v0[0], v0[1], v0[2])) == 0.0);
  cv::Matx33d tiny;
  cv::Rodrigues(cv::Vec3d(1e-9, 0, 0), tiny);
  const auto vt = labelpose::rotation_to_convention(tiny, RotationConvention::kRotationVector);
  CHECK(vt[0] == Approx(1e-9).epsilon(1e-6));
}

TEST_CASE("convention_to_rotation rejects wrong counts and non-finite values") {
  auto r = labelpose::convention_to_rotation({1, 2}, RotationConvention::kKukaABC);
  REQUIRE_FALSE(r.ok());
  CHECK_THAT(r.error(), Catch::Contains("expected 3 values"));
  CHECK_FALSE(labelpose::convention_to_rotation({0, NAN, 0}, RotationConvention::kFanucWPR).ok());
  CHECK_FALSE(labelpose::convention_to_rotation({1, 0, 0}, RotationConvention::kQuaternion).ok());
}
