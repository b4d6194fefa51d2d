// SPDX-License-Identifier: Apache-2.0
// PixelRays: the kept per-pixel rays equal a direct cv::undistortPoints call, from any thread.
#include <catch2/catch.hpp>
#include <opencv2/calib3d.hpp>
#include <thread>

#include "pipeline/photometric_refiner.hpp"
#include "pipeline/pixel_rays.hpp"
#include "tests/pipeline/refine_test_scene.hpp"

namespace {

const cv::Matx33d kM(1010, 0, 655.5, 0, 1005, 470.25, 0, 0, 1);
const cv::Mat kD = (cv::Mat_<double>(1, 5) << -0.28, 0.11, 0.0012, -0.0009, -0.02);

std::vector<cv::Point2d> direct(const std::vector<cv::Point>& px) {
  std::vector<cv::Point2d> in(px.begin(), px.end()), out;
  cv::undistortPoints(in, out, kM, kD, cv::noArray(), cv::noArray(),
                      labelpose::precise_undistort_criteria());
  return out;
}

}  // namespace

TEST_CASE("pixel rays equal cv::undistortPoints, across tiles, corners and outside the image",
          "[pixel_rays]") {
  const cv::Size size(1280, 960);
  labelpose::PixelRays rays(kM, kD, size);
  std::vector<cv::Point> px;
  for (int y = 20; y < 90; ++y)
    for (int x = 50; x < 150; x += 3) px.emplace_back(x, y);  // crosses tile borders 64, 96, 128
  for (const cv::Point p : {cv::Point(0, 0), cv::Point(1279, 959), cv::Point(1279, 0),
                            cv::Point(-3, 10), cv::Point(1280, 959), cv::Point(40, 960)})
    px.push_back(p);
  std::vector<cv::Point2d> got;
  rays.lookup(px, got);
  const std::vector<cv::Point2d> want = direct(px);
  REQUIRE(got.size() == want.size());
  int differ = 0;
  for (size_t i = 0; i < px.size(); ++i) differ += got[i] == want[i] ? 0 : 1;
  CHECK(differ == 0);
  // A second lookup reads what the first one kept.
  std::vector<cv::Point2d> again;
  rays.lookup(px, again);
  CHECK(again == got);
}

TEST_CASE("pixel rays filled from two threads at once give the direct values", "[pixel_rays]") {
  labelpose::PixelRays rays(kM, kD, cv::Size(640, 480));
  std::vector<cv::Point> px;
  for (int y = 0; y < 480; y += 5)
    for (int x = 0; x < 640; x += 7) px.emplace_back(x, y);
  std::vector<cv::Point2d> a, b;
  std::thread t([&] { rays.lookup(px, a); });
  rays.lookup(px, b);
  t.join();
  CHECK(a == b);
  CHECK(a == direct(px));
}

TEST_CASE("the photometric refiner gives the same plane with kept pixel rays", "[pixel_rays]") {
  refine_test::LabelSceneSpec spec;
  spec.seed = 4;
  spec.tilt_deg = 20;
  const auto scene = refine_test::render_label_scene(spec);
  const cv::Vec3d n = scene.normal;
  const auto initial = labelpose::plane_from_point_normal(scene.centre_mm * 1.01,
                                                          cv::Vec3d(n[0] + 0.05, n[1], n[2]));
  const labelpose::PixelRays rays(scene.calib.M1, scene.calib.D1, scene.left.size());
  const auto direct_result = labelpose::refine_plane_photometric(
      scene.left, scene.right, scene.calib, scene.corners_left_px, initial, {});
  const auto kept_result = labelpose::refine_plane_photometric(
      scene.left, scene.right, scene.calib, scene.corners_left_px, initial, {}, &rays);
  REQUIRE(direct_result.ok);
  REQUIRE(kept_result.ok);
  CHECK(kept_result.plane.normal == direct_result.plane.normal);
  CHECK(kept_result.plane.distance_mm == direct_result.plane.distance_mm);
  CHECK(kept_result.iterations == direct_result.iterations);
}
