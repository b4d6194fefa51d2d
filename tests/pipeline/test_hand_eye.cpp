// SPDX-License-Identifier: Apache-2.0
// Eye-to-hand solve on synthetic robot poses with known robot_from_cam and flange_from_board.
#include <catch2/catch.hpp>
#include <opencv2/calib3d.hpp>
#include <random>

#include "pipeline/hand_eye.hpp"
#include "tests/support/rigid_transforms.hpp"

using labelpose::RigidTransform;
using labelpose::test::rigid_transform;

namespace {

struct Rig {
  RigidTransform robot_from_cam =
      rigid_transform({3.0, 0.2, -0.1}, {650, -40, 1450});  // looking down
  RigidTransform flange_from_board = rigid_transform({0.05, -0.1, 0.3}, {-60, -40, 25});
};

// Boards 700..1100 mm in front of the camera, tilted up to ~35 deg; the robot pose follows.
std::vector<labelpose::HandEyeObservation> observe(const Rig& rig, int n, double robot_noise_mm,
                                                   double robot_noise_deg, double cam_noise_mm,
                                                   double cam_noise_deg, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, 1);
  auto jitter = [&](const RigidTransform& t, double mm, double deg) {
    const auto d =
        rigid_transform(cv::Vec3d(g(rng), g(rng), g(rng)) * (deg * CV_PI / 180 / std::sqrt(3.0)),
                        cv::Vec3d(g(rng), g(rng), g(rng)) * (mm / std::sqrt(3.0)));
    return labelpose::compose(d, t);
  };
  std::vector<labelpose::HandEyeObservation> obs;
  for (int i = 0; i < n; ++i) {
    const auto cam_from_board =
        rigid_transform(cv::Vec3d(CV_PI + u(rng) * 0.6, u(rng) * 0.6, u(rng) * 1.0),
                        {u(rng) * 150, u(rng) * 100, 900 + u(rng) * 200});
    labelpose::HandEyeObservation o;
    o.name = "pose" + std::to_string(i);
    o.robot_from_flange = labelpose::compose(labelpose::compose(rig.robot_from_cam, cam_from_board),
                                             rig.flange_from_board.inverse());
    o.robot_from_flange = jitter(o.robot_from_flange, robot_noise_mm, robot_noise_deg);
    o.cam_from_board = jitter(cam_from_board, cam_noise_mm, cam_noise_deg);
    obs.push_back(o);
  }
  return obs;
}

}  // namespace

TEST_CASE("eye-to-hand recovers robot_from_cam exactly from noise-free poses") {
  const Rig rig;
  const auto obs = observe(rig, 10, 0, 0, 0, 0, 1);
  for (auto method :
       {labelpose::HandEyeOptions::Method::kShah, labelpose::HandEyeOptions::Method::kLi}) {
    labelpose::HandEyeOptions opt;
    opt.method = method;
    const auto r = labelpose::solve_eye_to_hand(obs, opt);
    REQUIRE(r.success);
    CHECK(cv::norm(r.robot_from_cam.t_mm - rig.robot_from_cam.t_mm) < 1e-6);
    CHECK(labelpose::rotation_difference_deg(r.robot_from_cam.R, rig.robot_from_cam.R) < 1e-6);
    CHECK(cv::norm(r.flange_from_board.t_mm - rig.flange_from_board.t_mm) < 1e-6);
    CHECK(r.report.residual_translation_max_mm < 1e-6);
  }
}

TEST_CASE("eye-to-hand with realistic noise stays within 1.5 mm and 0.1 deg") {
  // Robot repeatability ~0.1 mm / 0.02 deg; stereo board pose ~0.3 mm / 0.05 deg.
  const Rig rig;
  labelpose::HandEyeOptions opt;
  opt.residual_point_in_board_mm = {100, 62.5, 0};
  double worst_t = 0, worst_r = 0;
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const auto obs = observe(rig, 15, 0.1, 0.02, 0.3, 0.05, seed);
    const auto r = labelpose::solve_eye_to_hand(obs, opt);
    REQUIRE(r.success);
    worst_t = std::max(worst_t, cv::norm(r.robot_from_cam.t_mm - rig.robot_from_cam.t_mm));
    worst_r = std::max(
        worst_r, labelpose::rotation_difference_deg(r.robot_from_cam.R, rig.robot_from_cam.R));
    CHECK(r.report.residual_translation_rms_mm < 1.0);
    CHECK(r.report.residual_translation_rms_mm > 0.05);  // the noise is seen, not hidden
    CHECK(r.residuals.size() == obs.size());
  }
  INFO("worst translation error " << worst_t << " mm, rotation " << worst_r << " deg");
  CHECK(worst_t < 1.5);
  CHECK(worst_r < 0.1);
}

TEST_CASE("eye-to-hand refuses too few poses and poses without rotation") {
  const Rig rig;
  auto obs = observe(rig, 2, 0, 0, 0, 0, 3);
  auto r = labelpose::solve_eye_to_hand(obs, {});
  CHECK_FALSE(r.success);
  CHECK_THAT(r.message, Catch::Contains("at least 3"));
  obs = observe(rig, 5, 0, 0, 0, 0, 3);
  for (auto& o : obs) {  // pure translations of the flange
    o.robot_from_flange.R = obs[0].robot_from_flange.R;
  }
  r = labelpose::solve_eye_to_hand(obs, {});
  CHECK_FALSE(r.success);
  CHECK_THAT(r.message, Catch::Contains("rotate"));
}
