// SPDX-License-Identifier: Apache-2.0
// The occlusion check on rendered labels with known planes: one seen whole, one partly under a
// closer box, and the whole one again with a plane that is off.
#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/occlusion_check.hpp"
#include "tests/support/scene_renderer.hpp"

using namespace labelpose;
using namespace labelpose::testing;

TEST_CASE("occlusion check: a label under a closer box disagrees, a whole one does not",
          "[pipeline][occlusion]") {
  const RigGeometry rig = RigGeometry::close();
  const double z = 850;
  const std::vector<LabelSpec> specs{
      {{-150, -60, z}, {0.1, 0.2, -1}, 20, 100, 60, -1},  // 0: seen whole
      {{150, 60, z}, {0, 0, -1}, 0, 120, 80, -1},         // 1: its corner under label 2's box
      {{190, 95, z - 120}, {0, 0, -1}, 0, 60, 40, -1},    // 2: closer, on top of 1
  };
  const Scene scene = render_scene(rig, SceneOptions{}, specs, 11);
  REQUIRE(scene.labels.size() == specs.size());
  REQUIRE(scene.labels[0].fully_visible);
  REQUIRE_FALSE(scene.labels[1].fully_visible);

  const TruthLabel& whole = scene.labels[0];
  const OcclusionCheck a = check_occlusion(scene.left, scene.right, scene.calib,
                                           whole.pose.corners_left_px, plane_of(whole), 30);
  REQUIRE(a.ok);
  // Every pixel inside the outline but for a 2 px inset is compared, or stood for by a sample.
  std::vector<cv::Point2f> outline(whole.pose.corners_left_px.begin(),
                                   whole.pose.corners_left_px.end());
  const double area = cv::contourArea(outline);
  CHECK(a.pixels > 0.8 * area);
  CHECK(a.pixels < area);
  CHECK(a.worst < 0.02);
  CHECK(a.noise_grey < 6);

  const TruthLabel& hidden = scene.labels[1];
  const OcclusionCheck b = check_occlusion(scene.left, scene.right, scene.calib,
                                           hidden.pose.corners_left_px, plane_of(hidden), 30);
  REQUIRE(b.ok);
  CHECK(b.worst > 0.1);
  // Only the quarters near the box disagree: the far ones are seen whole by both cameras.
  int clean = 0;
  for (double d : b.disagreeing) clean += d < 0.02 ? 1 : 0;
  CHECK(clean >= 1);

  // The whole label with its plane 15 mm too far: its print lands elsewhere in the right image.
  Plane off = plane_of(whole);
  off.offset_mm += 15;  // the normal points toward the camera: a larger offset is farther
  const OcclusionCheck c =
      check_occlusion(scene.left, scene.right, scene.calib, whole.pose.corners_left_px, off, 30);
  REQUIRE(c.ok);
  CHECK(c.worst > a.worst);
  CHECK(c.noise_grey > a.noise_grey);
}

TEST_CASE("occlusion check: too small or degenerate input says nothing", "[pipeline][occlusion]") {
  const RigGeometry rig = RigGeometry::close();
  const Scene scene =
      render_scene(rig, SceneOptions{}, {{{0, 0, 850}, {0, 0, -1}, 0, 100, 60, -1}}, 12);
  REQUIRE(scene.labels.size() == 1);
  const Plane p = plane_of(scene.labels[0]);
  // A 6-pixel square.
  const std::array<cv::Point2d, 4> tiny{cv::Point2d(600, 400), cv::Point2d(606, 400),
                                        cv::Point2d(606, 406), cv::Point2d(600, 406)};
  CHECK_FALSE(check_occlusion(scene.left, scene.right, scene.calib, tiny, p, 30).ok);
  CHECK_FALSE(check_occlusion(cv::Mat(), scene.right, scene.calib,
                              scene.labels[0].pose.corners_left_px, p, 30)
                  .ok);
  // A plane the rays meet behind the camera.
  Plane behind = p;
  behind.offset_mm = -behind.offset_mm;
  CHECK_FALSE(check_occlusion(scene.left, scene.right, scene.calib,
                              scene.labels[0].pose.corners_left_px, behind, 30)
                  .ok);
}

// Bench scenes 11 of seed 4 and 6 of seed 10 (close geometry), labels 5 and 8: a closer box clips
// a corner of each, hiding 8 and 31 of its pixels (left and right image) and 82 and 0. So few
// pixels, all within 2 px of the outline, make no quarter's share; the band along the outline
// holds them. Every label seen whole in the two scenes agrees there.
TEST_CASE("occlusion check: a box that just clips a label disagrees along its outline",
          "[pipeline][occlusion]") {
  for (const auto& [seed, clipped] : {std::pair<std::uint64_t, size_t>{4011, 5}, {10006, 8}}) {
    INFO("bench scene " << seed);
    const Scene scene = render_scene(RigGeometry::close(), SceneOptions{}, seed);
    REQUIRE(scene.labels.size() > clipped);
    int whole = 0;
    for (size_t i = 0; i < scene.labels.size(); ++i) {
      const TruthLabel& t = scene.labels[i];
      if (!t.inside_images || (!t.fully_visible && i != clipped)) continue;
      INFO("label " << i);
      const OcclusionCheck c = check_occlusion(scene.left, scene.right, scene.calib,
                                               t.pose.corners_left_px, plane_of(t), 15);
      REQUIRE(c.ok);
      if (i == clipped) {
        REQUIRE_FALSE(t.fully_visible);
        CHECK(c.worst < 0.02);
        CHECK(c.outline_disagreeing >= 3);
      } else {
        CHECK(c.outline_disagreeing < 3);
        ++whole;
      }
    }
    CHECK(whole >= 8);
  }
}
