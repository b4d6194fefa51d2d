// SPDX-License-Identifier: Apache-2.0
// Photometric plane refinement against exactly rendered stereo labels with a known plane.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>

#include "pipeline/photometric_refiner.hpp"
#include "tests/pipeline/refine_test_scene.hpp"

namespace {

struct PlaneError {
  double centre_mm;  // distance between the refined and the true centre along the true centre ray
  double normal_deg;
};

PlaneError plane_error(const refine_test::LabelScene& scene, const labelpose::PlaneInLeft& plane) {
  const cv::Vec3d ray = scene.centre_mm / scene.centre_mm[2];
  cv::Vec3d hit;
  REQUIRE(labelpose::intersect_ray(plane, cv::Point2d(ray[0], ray[1]), hit));
  const double dot = std::clamp(plane.normal.dot(scene.normal), -1.0, 1.0);
  return {cv::norm(hit - scene.centre_mm), std::acos(dot) * 180.0 / CV_PI};
}

// The truth plane moved 20 mm away along the centre ray and tilted by 5 degrees.
labelpose::PlaneInLeft perturbed_plane(const refine_test::LabelScene& scene, double depth_mm,
                                       double tilt_deg) {
  cv::Matx33d tilt;
  cv::Rodrigues(cv::Vec3d(0.6, 0.8, 0) * (tilt_deg * CV_PI / 180), tilt);
  const double range = cv::norm(scene.centre_mm);
  return labelpose::plane_from_point_normal(scene.centre_mm * ((range + depth_mm) / range),
                                            tilt * scene.normal);
}

void check_convergence(double baseline_mm, double distance_mm, double noise, double max_mean_mm,
                       double max_mm, double max_mean_deg) {
  double sum_mm = 0, sum_deg = 0;
  const int seeds = 3;
  for (int seed = 1; seed <= seeds; ++seed) {
    refine_test::LabelSceneSpec spec;
    spec.seed = static_cast<std::uint64_t>(seed);
    spec.baseline_mm = baseline_mm;
    spec.noise_sigma = noise;
    spec.centre_mm = cv::Vec3d(220, -140, 1500) * (distance_mm / 1500);
    spec.tilt_deg = 12.0 * seed;
    spec.in_plane_deg = 7 + 25.0 * seed;
    const auto scene = refine_test::render_label_scene(spec);
    const auto initial = perturbed_plane(scene, 20, 5);
    const PlaneError before = plane_error(scene, initial);
    REQUIRE(before.centre_mm > 15);

    const auto r = labelpose::refine_plane_photometric(scene.left, scene.right, scene.calib,
                                                       scene.corners_left_px, initial, {});
    INFO(r.message);
    REQUIRE(r.ok);
    const PlaneError after = plane_error(scene, r.plane);
    std::printf(
        "photometric B %.0f mm Z %.0f mm seed %d: centre %.4f mm normal %.4f deg (from %.1f mm "
        "%.1f deg), rms %.2f grey, %d px, %d iterations, blur %.3f/%.3f px\n",
        baseline_mm, distance_mm, seed, after.centre_mm, after.normal_deg, before.centre_mm,
        before.normal_deg, r.rms_grey, r.pixels, r.iterations, r.blur_left_px, r.blur_right_px);
    CHECK(after.centre_mm <= max_mm);
    CHECK(std::abs(r.depth_change_mm) > 15);  // it moved, and by about the perturbation
    CHECK(r.rms_grey < 3 * noise + 1);
    sum_mm += after.centre_mm;
    sum_deg += after.normal_deg;
  }
  CHECK(sum_mm / seeds <= max_mean_mm);
  CHECK(sum_deg / seeds <= max_mean_deg);
}

}  // namespace

TEST_CASE("photometric refiner converges at 1.5 m with a 50 mm baseline") {
  check_convergence(50, 1500, 2.0, 0.3, 0.6, 1.2);
}

TEST_CASE("photometric refiner converges at 0.85 m with a 100 mm baseline") {
  check_convergence(100, 850, 2.5, 0.05, 0.1, 0.2);
}

TEST_CASE(
    "photometric refiner: quincunx and quarter samples of the finest level do as well as "
    "every pixel") {
  // From presmooth_sigma 0.7 px on, the levels are sampled every other pixel (a quincunx), and
  // the finest level of a region over quarter_grid_min_pixels every second row and column; just
  // under 0.7 px, every pixel. All count the same label pixels, and their planes are as accurate.
  constexpr int kGrids = 3;  // every pixel, quincunx, quarter
  const char* names[kGrids] = {"every pixel", "quincunx", "quarter"};
  double sum_mm[kGrids] = {0, 0, 0}, sum_deg[kGrids] = {0, 0, 0};
  const int seeds = 4;
  for (int seed = 1; seed <= seeds; ++seed) {
    refine_test::LabelSceneSpec spec;
    spec.seed = static_cast<std::uint64_t>(seed);
    spec.baseline_mm = 100;
    spec.noise_sigma = 2.5;
    spec.centre_mm = cv::Vec3d(130, -80, 850);
    spec.tilt_deg = 10.0 * seed;
    spec.in_plane_deg = 20 + 30.0 * seed;
    const auto scene = refine_test::render_label_scene(spec);
    const auto initial = perturbed_plane(scene, 20, 5);
    labelpose::PhotometricRefinerOptions options[kGrids];
    options[0].presmooth_sigma = 0.69;
    options[1].presmooth_sigma = 0.7;
    options[1].quarter_grid_min_pixels = 1 << 30;
    options[2].presmooth_sigma = 0.7;
    options[2].quarter_grid_min_pixels = 0;
    labelpose::PlaneRefinement r[kGrids];
    for (int g = 0; g < kGrids; ++g) {
      r[g] = labelpose::refine_plane_photometric(scene.left, scene.right, scene.calib,
                                                 scene.corners_left_px, initial, options[g]);
      INFO(names[g] << ": " << r[g].message);
      REQUIRE(r[g].ok);
      const PlaneError e = plane_error(scene, r[g].plane);
      std::printf("seed %d %s: %.4f mm %.4f deg, %d px, %d samples\n", seed, names[g], e.centre_mm,
                  e.normal_deg, r[g].pixels, r[g].samples);
      sum_mm[g] += e.centre_mm;
      sum_deg[g] += e.normal_deg;
    }
    CHECK(r[0].samples == r[0].pixels);
    for (int g = 1; g < kGrids; ++g) {
      INFO(names[g]);
      CHECK(std::abs(r[g].pixels - r[0].pixels) < 0.03 * r[0].pixels);
      const double share = g == 1 ? 0.5 : 0.25;
      CHECK(std::abs(r[g].samples - share * r[0].samples) < 0.03 * share * r[0].samples);
    }
  }
  for (int g = 1; g < kGrids; ++g) {
    INFO(names[g]);
    CHECK(sum_mm[g] / seeds < 0.05);
    CHECK(sum_mm[g] < 1.3 * sum_mm[0] + 0.01 * seeds);
    CHECK(sum_deg[g] < 1.3 * sum_deg[0] + 0.02 * seeds);
  }
}

TEST_CASE("photometric refiner leaves out the box's edge: a box ending 8 mm past the label") {
  // At 1.5 m the 6 px ring is 9 mm wide; with the blur it reaches past an 8 mm margin to the
  // floor 150 mm behind. With those pixels in: 0.36, 0.09 and 1.02 mm off.
  double sum_mm = 0, sum_deg = 0;
  for (int seed = 1; seed <= 3; ++seed) {
    refine_test::LabelSceneSpec spec;
    spec.seed = static_cast<std::uint64_t>(seed);
    spec.long_mm = 70;
    spec.short_mm = 45;
    spec.box_margin_mm = 8;
    spec.tilt_deg = 10.0 * seed;
    spec.in_plane_deg = 7 + 25.0 * seed;
    const auto scene = refine_test::render_label_scene(spec);
    const auto r = labelpose::refine_plane_photometric(scene.left, scene.right, scene.calib,
                                                       scene.corners_left_px,
                                                       perturbed_plane(scene, 20, 5), {});
    INFO(r.message);
    REQUIRE(r.ok);
    const PlaneError e = plane_error(scene, r.plane);
    std::printf(
        "photometric, box edge 8 mm past the label, seed %d: centre %.4f mm normal %.4f deg\n",
        seed, e.centre_mm, e.normal_deg);
    CHECK(e.centre_mm <= 0.3);
    sum_mm += e.centre_mm;
    sum_deg += e.normal_deg;
  }
  CHECK(sum_mm / 3 <= 0.2);
  CHECK(sum_deg / 3 <= 4);  // a small label at 1.5 m: its normal rests on few pixels
}

TEST_CASE("photometric refiner rejects a wrong initial plane") {
  refine_test::LabelSceneSpec spec;
  spec.seed = 5;
  const auto scene = refine_test::render_label_scene(spec);

  // Far too deep: the refinement either fails to align or moves beyond the allowed change.
  const auto too_far = perturbed_plane(scene, 400, 0);
  const auto r1 = labelpose::refine_plane_photometric(scene.left, scene.right, scene.calib,
                                                      scene.corners_left_px, too_far, {});
  INFO(r1.message);
  CHECK_FALSE(r1.ok);
  CHECK_FALSE(r1.message.empty());
  CHECK(r1.plane.distance_mm == too_far.distance_mm);

  // The right image of a different label: nothing aligns, the residual gives it away.
  refine_test::LabelSceneSpec other = spec;
  other.seed = 9;
  other.in_plane_deg = 70;
  const auto wrong = refine_test::render_label_scene(other);
  const auto initial = perturbed_plane(scene, 5, 2);
  const auto r2 = labelpose::refine_plane_photometric(scene.left, wrong.right, scene.calib,
                                                      scene.corners_left_px, initial, {});
  INFO(r2.message);
  CHECK_FALSE(r2.ok);
  CHECK(r2.plane.normal == initial.normal);

  // The same call with the right image succeeds: the rejection above is about the content.
  const auto r3 = labelpose::refine_plane_photometric(scene.left, scene.right, scene.calib,
                                                      scene.corners_left_px, initial, {});
  CHECK(r3.ok);
}

TEST_CASE("photometric refiner options validate names the key") {
  labelpose::PhotometricRefinerOptions opt;
  CHECK(opt.validate().ok());
  opt.levels = 0;
  REQUIRE_FALSE(opt.validate().ok());
  CHECK(opt.validate().error().find("levels") != std::string::npos);
  opt = {};
  opt.huber_k = -1;
  REQUIRE_FALSE(opt.validate().ok());
  CHECK(opt.validate().error().find("huber_k") != std::string::npos);
}

TEST_CASE("plane helpers: point-normal construction and ray intersection agree") {
  const cv::Vec3d point(100, -50, 1200);
  const auto plane = labelpose::plane_from_point_normal(point, cv::Vec3d(0.2, -0.1, 1));
  CHECK(plane.normal.dot(point) < 0);  // flipped toward the camera
  CHECK(plane.distance_mm > 0);
  cv::Vec3d hit;
  REQUIRE(
      labelpose::intersect_ray(plane, cv::Point2d(point[0] / point[2], point[1] / point[2]), hit));
  CHECK(cv::norm(hit - point) < 1e-9);
}

TEST_CASE("photometric refiner takes the outline blur it is given instead of fitting it again") {
  refine_test::LabelSceneSpec spec;
  spec.seed = 2;
  spec.tilt_deg = 15;
  const auto scene = refine_test::render_label_scene(spec);
  const auto initial = perturbed_plane(scene, 20, 5);
  auto refine = [&](labelpose::OutlineBlur blur) {
    return labelpose::refine_plane_photometric(scene.left, scene.right, scene.calib,
                                               scene.corners_left_px, initial, {}, nullptr, blur);
  };
  const auto fitted = refine({});  // none known: it fits them
  REQUIRE(fitted.ok);
  REQUIRE(fitted.blur_left_px > 0);
  REQUIRE(fitted.blur_right_px > 0);

  // The blurs it fitted itself, handed over: the same refinement.
  const auto same = refine({fitted.blur_left_px, fitted.blur_right_px});
  REQUIRE(same.ok);
  CHECK(same.plane.normal == fitted.plane.normal);
  CHECK(same.plane.distance_mm == fitted.plane.distance_mm);

  // Other blurs are used as given (the right camera far blurrier: the left patch is blurred
  // to match, and the alignment ends elsewhere).
  const auto given = refine({0.5, 2.5});
  CHECK(given.blur_left_px == 0.5);
  CHECK(given.blur_right_px == 2.5);
  CHECK(given.plane.distance_mm != fitted.plane.distance_mm);

  // Only one of the two known: both are fitted, as without.
  const auto half = refine({0.5, 0});
  CHECK(half.blur_left_px == fitted.blur_left_px);
  CHECK(half.plane.distance_mm == fitted.plane.distance_mm);
}
