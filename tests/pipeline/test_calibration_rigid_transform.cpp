// SPDX-License-Identifier: Apache-2.0
// RigidTransform algebra and the robot_from_cam file written by `labelpose handeye`.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <opencv2/calib3d.hpp>

#include "pipeline/rigid_transform.hpp"
#include "tests/support/rigid_transforms.hpp"

using labelpose::RigidTransform;
using labelpose::test::rigid_transform;

namespace {

std::filesystem::path temp_dir() {
  auto d =
      std::filesystem::temp_directory_path() / ("labelpose_rigid_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace

TEST_CASE("rigid transforms compose, invert and apply as x_in_b = R x_in_a + t") {
  const auto b_from_a = rigid_transform({0.1, -0.2, 0.3}, {10, 20, 30});
  const auto c_from_b = rigid_transform({-0.5, 0.4, 0.05}, {-100, 5, 2});
  const cv::Vec3d x_in_a(1, 2, 3);
  const auto c_from_a = labelpose::compose(c_from_b, b_from_a);
  CHECK(cv::norm(c_from_a.apply(x_in_a) - c_from_b.apply(b_from_a.apply(x_in_a))) < 1e-12);
  CHECK(cv::norm(b_from_a.inverse().apply(b_from_a.apply(x_in_a)) - x_in_a) < 1e-12);
  const cv::Vec4d h = b_from_a.matrix() * cv::Vec4d(1, 2, 3, 1);
  CHECK(cv::norm(cv::Vec3d(h[0], h[1], h[2]) - b_from_a.apply(x_in_a)) < 1e-12);
  CHECK(labelpose::rotation_difference_deg(b_from_a.R, b_from_a.R) == Approx(0).margin(1e-9));
  CHECK(labelpose::rotation_difference_deg(
            cv::Matx33d::eye(), rigid_transform({0, 0, 0.01}, {}).R) == Approx(0.01 * 180 / CV_PI));
}

TEST_CASE("robot_from_cam file round-trips and refuses bad content") {
  const auto dir = temp_dir();
  const auto robot_from_cam = rigid_transform({2.5, 0.3, -0.4}, {812.5, -120.25, 1430});
  labelpose::HandEyeReport report;
  report.poses_used = 12;
  report.residual_translation_rms_mm = 0.4;
  report.method = "test";
  const auto path = (dir / "robot.yaml").string();
  REQUIRE(labelpose::save_robot_from_cam(robot_from_cam, report, path).ok());
  auto loaded = labelpose::load_robot_from_cam(path);
  REQUIRE(loaded.ok());
  CHECK(cv::norm(loaded->R - robot_from_cam.R, cv::NORM_INF) < 1e-12);
  CHECK(cv::norm(loaded->t_mm - robot_from_cam.t_mm) < 1e-9);

  auto missing = labelpose::load_robot_from_cam((dir / "none.yaml").string());
  REQUIRE_FALSE(missing.ok());
  CHECK_THAT(missing.error(), Catch::Contains("none.yaml"));

  const auto no_key = (dir / "nokey.yaml").string();
  std::ofstream(no_key) << "%YAML:1.0\nunits: mm\n";
  auto r1 = labelpose::load_robot_from_cam(no_key);
  REQUIRE_FALSE(r1.ok());
  CHECK_THAT(r1.error(), Catch::Contains("robot_from_cam"));

  const auto not_rot = (dir / "notrot.yaml").string();
  std::ofstream(not_rot) << "%YAML:1.0\nrobot_from_cam: !!opencv-matrix\n  rows: 4\n  cols: 4\n"
                            "  dt: d\n  data: [2, 0, 0, 1, 0, 1, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1]\n";
  auto r2 = labelpose::load_robot_from_cam(not_rot);
  REQUIRE_FALSE(r2.ok());
  CHECK_THAT(r2.error(), Catch::Contains("rotation"));
  std::filesystem::remove_all(dir);
}
