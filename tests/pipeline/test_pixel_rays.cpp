// SPDX-License-Identifier: Apache-2.0
// PixelRays: the kept per-pixel rays equal a direct undistort_points_precise() call, from any
// thread; and that inversion of the lens model itself.
#include <catch2/catch.hpp>
#include <opencv2/calib3d.hpp>
#include <thread>

#include "pipeline/lens_distortion.hpp"
#include "pipeline/photometric_refiner.hpp"
#include "pipeline/pixel_rays.hpp"
#include "tests/pipeline/refine_test_scene.hpp"

namespace {

const cv::Matx33d kM(1010, 0, 655.5, 0, 1005, 470.25, 0, 0, 1);
const cv::Mat kD = (cv::Mat_<double>(1, 5) << -0.28, 0.11, 0.0012, -0.0009, -0.02);

std::vector<cv::Point2d> direct(const std::vector<cv::Point>& px) {
  std::vector<cv::Point2d> in(px.begin(), px.end()), out;
  labelpose::undistort_points_precise(in, kM, kD, out);
  return out;
}

// Raw pixels (x, y) of the normalised points, through OpenCV's own projection.
std::vector<cv::Point2d> project(const std::vector<cv::Point2d>& norm, const cv::Mat& D) {
  std::vector<cv::Point3d> rays;
  for (const auto& p : norm) rays.emplace_back(p.x, p.y, 1.0);
  std::vector<cv::Point2d> px;
  cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), kM, D, px);
  return px;
}

// Every 8th pixel of a 1280x960 image, corners included.
std::vector<cv::Point2d> grid() {
  std::vector<cv::Point2d> px;
  for (int y = 0; y <= 960; y += 8)
    for (int x = 0; x <= 1280; x += 8) px.emplace_back(x - 0.5, y - 0.5);
  return px;
}

double max_distance(const std::vector<cv::Point2d>& a, const std::vector<cv::Point2d>& b) {
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, cv::norm(a[i] - b[i]));
  return m;
}

}  // namespace

TEST_CASE("pixel rays equal a direct undistortion, across tiles, corners and outside the image",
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

TEST_CASE("undistortion inverts a wide lens to a nanopixel, where OpenCV's iteration falls short",
          "[pixel_rays]") {
  // k1 = -0.4: cv::undistortPoints with precise_undistort_criteria() comes back more than a
  // micropixel off at the image corners.
  const cv::Mat wide = (cv::Mat_<double>(1, 5) << -0.4, 0.16, 0.0012, -0.0009, -0.03);
  const std::vector<cv::Point2d> px = grid();
  std::vector<cv::Point2d> ours, opencv;
  labelpose::undistort_points_precise(px, kM, wide, ours);
  cv::undistortPoints(px, opencv, kM, wide, cv::noArray(), cv::noArray(),
                      labelpose::precise_undistort_criteria());
  CHECK(max_distance(project(ours, wide), px) < 1e-9);
  CHECK(max_distance(project(opencv, wide), px) > 1e-6);
}

TEST_CASE("undistortion agrees with OpenCV's to its precision, for the rational model",
          "[pixel_rays]") {
  const cv::Mat rational =
      (cv::Mat_<double>(1, 8) << -0.2, 0.05, 0.0008, -0.0005, 0.01, 0.02, 0.003, 0.001);
  const std::vector<cv::Point2d> px = grid();
  std::vector<cv::Point2d> ours, opencv;
  labelpose::undistort_points_precise(px, kM, rational, ours);
  cv::undistortPoints(
      px, opencv, kM, rational, cv::noArray(), cv::noArray(),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 500, 1e-15));
  CHECK(max_distance(ours, opencv) < 1e-12);
  CHECK(max_distance(project(ours, rational), px) < 1e-9);
}

TEST_CASE("undistortion leaves a thin-prism lens to OpenCV", "[pixel_rays]") {
  const cv::Mat prism = (cv::Mat_<double>(1, 12) << -0.08, 0.02, 0.0004, -0.0003, 0, 0, 0, 0, 0.002,
                         -0.001, 0.001, 0.0005);
  const std::vector<cv::Point2d> px = grid();
  std::vector<cv::Point2d> ours, opencv;
  labelpose::undistort_points_precise(px, kM, prism, ours);
  cv::undistortPoints(px, opencv, kM, prism, cv::noArray(), cv::noArray(),
                      labelpose::precise_undistort_criteria());
  CHECK(ours == opencv);
}

TEST_CASE("the lens model projects as OpenCV does, for the 5- and 8-entry models and none",
          "[pixel_rays]") {
  const cv::Mat rational =
      (cv::Mat_<double>(1, 8) << -0.2, 0.05, 0.0008, -0.0005, 0.01, 0.02, 0.003, 0.001);
  for (const cv::Mat& D : {kD, rational, cv::Mat()}) {
    INFO("distortion entries: " << D.total());
    const auto lens = labelpose::LensDistortion::from(D, "D");
    REQUIRE(lens);
    std::vector<cv::Point2d> norm;
    for (const auto& p : grid()) norm.emplace_back((p.x - 655.5) / 1010, (p.y - 470.25) / 1005);
    std::vector<cv::Point2d> ours;
    for (const auto& p : norm) ours.push_back(lens->to_pixel(kM, p.x, p.y));
    CHECK(max_distance(ours, project(norm, D)) < 1e-9);
  }
}
