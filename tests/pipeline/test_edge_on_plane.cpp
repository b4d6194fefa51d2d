// SPDX-License-Identifier: Apache-2.0
// The edge-on-plane check on rendered cut-corner labels with known planes: the chamfer carried
// through its own label's plane lands on the edge the other camera sees; carried through a plane 60
// mm farther (as the edge of a box 60 mm closer than the label would be), it does not.
#include <catch2/catch.hpp>
#include <opencv2/calib3d.hpp>

#include "pipeline/edge_on_plane.hpp"
#include "tests/support/scene_renderer.hpp"

using namespace labelpose;
using namespace labelpose::testing;

namespace {

// The chamfer's two ends (left camera frame, mm): cut_leg_mm from the cut corner along both sides.
std::vector<cv::Point3d> chamfer_ends_mm(const TruthLabel& t) {
  const int c = t.cut_corner_index;
  const cv::Vec3d corner = t.pose.corners_mm[c];
  const cv::Vec3d to_next = t.pose.corners_mm[(c + 1) % 4] - corner;
  const cv::Vec3d to_prev = t.pose.corners_mm[(c + 3) % 4] - corner;
  return {cv::Point3d(corner + to_next * (t.cut_leg_mm / cv::norm(to_next))),
          cv::Point3d(corner + to_prev * (t.cut_leg_mm / cv::norm(to_prev)))};
}

// Those ends in the left (right: false) image, raw pixels.
std::array<cv::Point2d, 2> chamfer_px(const Scene& scene, const TruthLabel& t, bool left) {
  cv::Vec3d rvec(0, 0, 0), tvec(0, 0, 0);
  if (!left) {
    cv::Rodrigues(scene.calib.R, rvec);
    tvec = scene.calib.T;
  }
  std::vector<cv::Point2d> px;
  cv::projectPoints(chamfer_ends_mm(t), rvec, tvec, left ? scene.calib.M1 : scene.calib.M2,
                    left ? scene.calib.D1 : scene.calib.D2, px);
  return {px[0], px[1]};
}

cv::Point2d centroid_left_px(const TruthLabel& t) {
  cv::Point2d c(0, 0);
  for (const auto& p : t.pose.corners_left_px) c += 0.25 * p;
  return c;
}

}  // namespace

TEST_CASE("edge on plane: a chamfer lies on its label's plane, an edge 60 mm off it does not",
          "[pipeline][edge_on_plane]") {
  // Both rigs: 60 mm off the plane is some 7 px of disparity at the close one, 1.3 px at the
  // paper's. The chamfers run at about 45 degrees to the image rows (the label's long side along
  // them), so about 0.7 of that shows across the edge.
  for (const bool close : {true, false}) {
    const RigGeometry rig = close ? RigGeometry::close() : RigGeometry::paper();
    const double z = close ? 850 : 1500;
    const std::vector<LabelSpec> specs{
        {{-120, -40, z}, {0.05, 0.1, -1}, 2, 120, 80, 1},
        {{140, 60, z + 40}, {-0.1, 0.05, -1}, -3, 100, 70, 3},
    };
    const Scene scene = render_scene(rig, SceneOptions{}, specs, close ? 21 : 22);
    REQUIRE(scene.labels.size() == specs.size());
    for (const TruthLabel& t : scene.labels) {
      INFO((close ? "close" : "paper") << " geometry, label at " << t.pose.centroid_mm);
      REQUIRE(t.fully_visible);
      REQUIRE(t.cut_leg_mm > 0);
      const auto ends = chamfer_px(scene, t, true);
      const EdgeOnPlane on = check_edge_on_plane(scene.left, scene.right, scene.calib, true, ends,
                                                 centroid_left_px(t), plane_of(t));
      REQUIRE(on.measured);
      CHECK(on.found);
      CHECK(std::abs(on.offset_px) < 0.25);

      // A whole side of the outline, the one opposite the cut.
      const int c = t.cut_corner_index;
      const EdgeOnPlane side = check_edge_on_plane(
          scene.left, scene.right, scene.calib, true,
          {t.pose.corners_left_px[(c + 2) % 4], t.pose.corners_left_px[(c + 3) % 4]},
          centroid_left_px(t), plane_of(t));
      REQUIRE(side.measured);
      CHECK(side.found);
      CHECK(std::abs(side.offset_px) < 0.25);

      Plane farther = plane_of(t);
      farther.offset_mm += 60 * std::abs(t.pose.z_axis[2]);  // 60 mm farther along the axis
      const EdgeOnPlane off = check_edge_on_plane(scene.left, scene.right, scene.calib, true, ends,
                                                  centroid_left_px(t), farther);
      REQUIRE(off.measured);
      CHECK((!off.found || std::abs(off.offset_px) > 0.5));
      if (!close) {
        // Within the search: found, and off by what the disparity difference shows across it.
        CHECK(off.found);
        CHECK(std::abs(off.offset_px) > 0.6);
        CHECK(std::abs(off.offset_px) < 1.4);
      }

      // The same from the right image into the left.
      cv::Point2d inside_right(0, 0);
      for (const auto& q : t.pose.corners_right_px) inside_right += 0.25 * q;
      const EdgeOnPlane back =
          check_edge_on_plane(scene.right, scene.left, scene.calib, false,
                              chamfer_px(scene, t, false), inside_right, plane_of(t));
      REQUIRE(back.measured);
      CHECK(back.found);
      CHECK(std::abs(back.offset_px) < 0.25);
    }
  }
}

TEST_CASE("edge on plane: too short an edge, or one outside the images, says nothing",
          "[pipeline][edge_on_plane]") {
  const Scene scene = render_scene(RigGeometry::close(), SceneOptions{},
                                   {{{0, 0, 850}, {0, 0, -1}, 0, 100, 60, 0}}, 23);
  REQUIRE(scene.labels.size() == 1);
  const TruthLabel& t = scene.labels[0];
  const cv::Point2d inside = centroid_left_px(t);
  const Plane p = plane_of(t);
  const std::array<cv::Point2d, 2> short_one{cv::Point2d(600, 400), cv::Point2d(602, 402)};
  CHECK_FALSE(check_edge_on_plane(scene.left, scene.right, scene.calib, true, short_one, inside, p)
                  .measured);
  const std::array<cv::Point2d, 2> outside{cv::Point2d(-50, -40), cv::Point2d(-20, -70)};
  CHECK_FALSE(
      check_edge_on_plane(scene.left, scene.right, scene.calib, true, outside, inside, p).measured);
  CHECK_FALSE(check_edge_on_plane(cv::Mat(), scene.right, scene.calib, true,
                                  chamfer_px(scene, t, true), inside, p)
                  .measured);
}
