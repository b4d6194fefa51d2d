// SPDX-License-Identifier: Apache-2.0
// The whole pipeline on rendered scenes with explicit labels: poses against the renderer's truth.
#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/label_detector.hpp"
#include "pipeline/pipeline.hpp"
#include "tests/support/scene_renderer.hpp"

using namespace labelpose;
using namespace labelpose::testing;

namespace {

double angle_deg(const cv::Vec3d& a, const cv::Vec3d& b) {
  return std::acos(std::clamp(a.dot(b) / (cv::norm(a) * cv::norm(b)), -1.0, 1.0)) * 180 / CV_PI;
}

// Whether reported label `l` is one for `truth`: its centroid within 0.3 of the truth's short side
// (the bench scorer's rule, tests/support/scene_score.hpp).
bool found_for(const LabelPose& l, const TruthLabel& truth) {
  return cv::norm(l.centroid_mm - truth.pose.centroid_mm) < 0.3 * truth.pose.short_side_mm;
}

void check_scene(const std::vector<LabelSpec>& specs, std::uint64_t seed) {
  const RigGeometry rig = RigGeometry::close();
  SceneOptions so;
  so.allow_border_labels = false;
  const Scene scene = render_scene(rig, so, specs, seed);
  REQUIRE_FALSE(scene.left.empty());
  auto pipeline = Pipeline::create(scene.calib, PipelineOptions{});
  REQUIRE(pipeline.ok());
  const PipelineResult r = pipeline->run(scene.left, scene.right);
  REQUIRE(r.ok);
  CHECK(r.labels.size() == specs.size());
  CHECK(r.best == 0);
  for (const auto& truth : scene.labels) {
    const LabelPose* found = nullptr;
    for (const auto& l : r.labels) {
      if (found_for(l, truth)) found = &l;
    }
    INFO("truth label at " << truth.pose.centroid_mm << ", candidates left " << r.left_candidates
                           << " right " << r.right_candidates);
    REQUIRE(found != nullptr);
    CHECK(cv::norm(found->centroid_mm - truth.pose.centroid_mm) < 3.0);
    CHECK(angle_deg(found->z_axis, truth.pose.z_axis) < 3.0);
    // X along the long side (either direction).
    CHECK(std::min(angle_deg(found->x_axis, truth.pose.x_axis),
                   angle_deg(found->x_axis, -truth.pose.x_axis)) < 3.0);
    CHECK(found->long_side_mm == Approx(truth.pose.long_side_mm).margin(3.0));
    CHECK(found->short_side_mm == Approx(truth.pose.short_side_mm).margin(3.0));
    CHECK(found->cut_corner == truth.pose.cut_corner);
    CHECK(cv::norm(found->x_axis.cross(found->y_axis) - found->z_axis) < 1e-9);
  }
}

// One label at the close geometry, tilted a little, alone on its box.
Scene one_tilted_label() {
  SceneOptions so;
  so.allow_border_labels = false;
  return render_scene(RigGeometry::close(), so, {{{-150, -60, 820}, {0.1, 0.05, -1}, 20, 120, 80}},
                      7);
}

// Bench scene `scene_seed` (bench_pipeline's seed * 1000 + scene) at `rig` with photometry `so`,
// rendered into `scene` and run through the default pipeline.
PipelineResult run_bench(const RigGeometry& rig, std::uint64_t scene_seed, const SceneOptions& so,
                         Scene& scene) {
  scene = render_scene(rig, so, scene_seed);
  auto pipeline = Pipeline::create(scene.calib, PipelineOptions{});
  REQUIRE(pipeline.ok());
  PipelineResult r = pipeline->run(scene.left, scene.right);
  REQUIRE(r.ok);
  return r;
}

// Bench scene `scene_seed` at `rig`, run through the default pipeline; `label` must exist there
// and be fully visible or not as `visible` says.
PipelineResult run_bench_scene(const RigGeometry& rig, std::uint64_t scene_seed, size_t label,
                               bool visible, TruthLabel& truth) {
  Scene scene;
  PipelineResult r = run_bench(rig, scene_seed, SceneOptions{}, scene);
  REQUIRE(scene.labels.size() > label);
  truth = scene.labels[label];
  REQUIRE(truth.fully_visible == visible);
  return r;
}

// `truth` is among the labels of `r`, within the paper geometry's accuracy bars (4 mm, 8 degrees),
// with its own outline.
LabelPose check_reported(const PipelineResult& r, const TruthLabel& truth) {
  const LabelPose* found = nullptr;
  for (const auto& l : r.labels)
    if (found_for(l, truth)) found = &l;
  REQUIRE(found != nullptr);
  CHECK(cv::norm(found->centroid_mm - truth.pose.centroid_mm) < 4.0);
  CHECK(angle_deg(found->z_axis, truth.pose.z_axis) < 8.0);
  CHECK(found->long_side_mm == Approx(truth.pose.long_side_mm).margin(5.0));
  CHECK(found->short_side_mm == Approx(truth.pose.short_side_mm).margin(5.0));
  return *found;
}

// Bench scene `scene_seed` at `rig` (the paper geometry unless given): the label at index `label`
// is reported as check_reported says.
LabelPose check_bench_label(std::uint64_t scene_seed, size_t label,
                            const RigGeometry& rig = RigGeometry::paper()) {
  INFO("bench scene " << scene_seed << ", label " << label);
  TruthLabel truth;
  return check_reported(run_bench_scene(rig, scene_seed, label, true, truth), truth);
}

// Bench scene `scene_seed` at the paper geometry with photometry `so`: every label of `labels` is
// fully visible and reported as check_reported says. Returns the pipeline's result.
PipelineResult check_bench_labels(std::uint64_t scene_seed, const std::vector<size_t>& labels,
                                  const SceneOptions& so, Scene* rendered = nullptr) {
  Scene local;
  Scene& scene = rendered != nullptr ? *rendered : local;
  const PipelineResult r = run_bench(RigGeometry::paper(), scene_seed, so, scene);
  for (const size_t label : labels) {
    INFO("bench scene " << scene_seed << ", label " << label);
    REQUIRE(scene.labels.size() > label);
    REQUIRE(scene.labels[label].fully_visible);
    check_reported(r, scene.labels[label]);
  }
  return r;
}

// The truth label's outline in the left image, for cv::pointPolygonTest.
std::vector<cv::Point2f> left_outline(const TruthLabel& truth) {
  std::vector<cv::Point2f> outline;
  for (const auto& p : truth.pose.corners_left_px) outline.emplace_back(p);
  return outline;
}

// A reported label's centroid in the left image: the mean of its corners (raw pixels).
cv::Point2f left_centroid(const LabelPose& reported) {
  cv::Point2d c(0, 0);
  for (const auto& p : reported.corners_left_px) c += 0.25 * p;
  return cv::Point2f(c);
}

// How far out of the truth's outline the reported left corners lie, in the mean (px), over the
// labels of `r` found for a fully visible truth label without a cut corner, with every corner
// within 2 px of the truth's (its own outline); `n` counts corners.
double mean_outward_left_px(const PipelineResult& r, const Scene& scene, int& n) {
  double sum = 0;
  n = 0;
  for (const auto& truth : scene.labels) {
    if (!truth.fully_visible || truth.cut_corner_index >= 0) continue;
    const cv::Point2d centre(left_centroid(truth.pose));
    for (const auto& l : r.labels) {
      if (!found_for(l, truth)) continue;
      std::array<double, 4> out{};
      bool own = true;
      for (int k = 0; k < 4; ++k) {
        const cv::Point2d& p = l.corners_left_px[k];
        cv::Point2d nearest = truth.pose.corners_left_px[0];
        for (const auto& q : truth.pose.corners_left_px)
          if (cv::norm(q - p) < cv::norm(nearest - p)) nearest = q;
        own = own && cv::norm(p - nearest) < 2.0;
        out[k] = (p - nearest).dot((nearest - centre) / cv::norm(nearest - centre));
      }
      if (!own) continue;
      for (const double o : out) sum += o;
      n += 4;
    }
  }
  return n > 0 ? sum / n : 0;
}

// A bench label that something hides in part must not be reported, nor any piece of it: no
// reported label may have its left-image centroid inside the label's left outline.
void check_bench_label_not_reported(const RigGeometry& rig, std::uint64_t scene_seed,
                                    size_t label) {
  TruthLabel truth;
  const PipelineResult r = run_bench_scene(rig, scene_seed, label, false, truth);
  const std::vector<cv::Point2f> outline = left_outline(truth);
  for (const auto& l : r.labels) {
    const cv::Point2f c = left_centroid(l);
    INFO("reported label at " << c << " px, " << l.long_side_mm << " x " << l.short_side_mm
                              << " mm");
    CHECK(cv::pointPolygonTest(outline, c, false) < 0);
  }
}

}  // namespace

TEST_CASE("pipeline: a frontal label at the close geometry", "[pipeline][end_to_end]") {
  check_scene({{{-150, -60, 820}, {0, 0, -1}, 20, 120, 80}}, 42);
}

TEST_CASE("pipeline: a frontal and a cut-corner label at the close geometry",
          "[pipeline][end_to_end]") {
  check_scene({{{-150, -60, 820}, {0, 0, -1}, 20, 120, 80},
               {{0, 200, 760}, {-0.1, 0.2, -1}, 70, 140, 90, 1}},
              42);
}

// Was a known gap (found in both images, not reported) until the edge refiner took the outermost
// rising edge instead of the strongest one.
TEST_CASE("pipeline: a label tilted by 25 degrees at the close geometry",
          "[pipeline][end_to_end]") {
  check_scene({{{160, 40, 900}, {0.4, -0.2, -1}, -35, 100, 60}}, 42);
}

TEST_CASE("pipeline: paper method runs on the same scene", "[pipeline][end_to_end]") {
  const RigGeometry rig = RigGeometry::close();
  SceneOptions so;
  so.allow_border_labels = false;
  const Scene scene = render_scene(rig, so, {{{0, 0, 850}, {0, 0, -1}, 10, 130, 80}}, 7);
  auto pipeline = Pipeline::create(scene.calib, PipelineOptions::paper());
  REQUIRE(pipeline.ok());
  const PipelineResult r = pipeline->run(scene.left, scene.right);
  REQUIRE(r.ok);
  REQUIRE(r.labels.size() == 1);
  CHECK(cv::norm(r.labels[0].centroid_mm - scene.labels[0].pose.centroid_mm) < 10.0);
}

TEST_CASE("pipeline: a label the right image's detector misses is found along its epipolar line",
          "[pipeline][end_to_end]") {
  Scene scene = one_tilted_label();
  REQUIRE(scene.labels.size() == 1);
  const TruthLabel& truth = scene.labels[0];
  // In the right image a bright bar leaves one corner for a bright square: the label's region
  // now always includes them and is no quad, so the detector does not find it there.
  const cv::Point2d c0 = truth.pose.corners_right_px[0];
  cv::Point2d centre(0, 0);
  for (const auto& p : truth.pose.corners_right_px) centre += 0.25 * p;
  const cv::Point2d out = c0 + 60.0 * (c0 - centre) / cv::norm(c0 - centre);
  cv::line(scene.right, c0 + 2.0 * (c0 - centre) / cv::norm(c0 - centre), out, 255, 3);
  cv::rectangle(scene.right, cv::Rect(cv::Point(out) - cv::Point(15, 15), cv::Size(30, 30)), 255,
                cv::FILLED);
  LabelDetector detector(DetectionOptions{});
  const LabelDetections rd = detector.detect(scene.right);
  for (const auto& q : rd.quads) {
    INFO("right quad at " << q.centroid_px);
    REQUIRE(cv::norm(q.centroid_px - centre) > 10);
  }
  auto pipeline = Pipeline::create(scene.calib, PipelineOptions{});
  REQUIRE(pipeline.ok());
  const PipelineResult r = pipeline->run(scene.left, scene.right);
  REQUIRE(r.ok);
  REQUIRE(r.labels.size() == 1);
  CHECK(r.recovered_labels == 1);
  CHECK(cv::norm(r.labels[0].centroid_mm - truth.pose.centroid_mm) < 1.0);
  CHECK(angle_deg(r.labels[0].z_axis, truth.pose.z_axis) < 1.5);
  CHECK(r.labels[0].long_side_mm == Approx(truth.pose.long_side_mm).margin(1.5));
}

TEST_CASE("pipeline: a left outline not reported is in `dropped` with the check that dropped it",
          "[pipeline][end_to_end]") {
  Scene scene = one_tilted_label();
  REQUIRE(scene.labels.size() == 1);
  cv::Point2d centre(0, 0);
  for (const auto& p : scene.labels[0].pose.corners_left_px) centre += 0.25 * p;
  auto pipeline = Pipeline::create(scene.calib, PipelineOptions{});
  REQUIRE(pipeline.ok());
  auto dropped_here = [&](const PipelineResult& r) {
    std::vector<std::string> reasons;
    for (const auto& d : r.dropped)
      if (cv::norm(d.centroid_left_px - centre) < 10) reasons.push_back(d.reason);
    return reasons;
  };
  // Reported: not dropped.
  PipelineResult r = pipeline->run(scene.left, scene.right);
  REQUIRE(r.ok);
  REQUIRE(r.labels.size() == 1);
  CHECK(dropped_here(r).empty());
  // The right camera sees a plain grey wall: the label is in the left image only, and nothing
  // along its epipolar line in the right image is its outline.
  const cv::Mat wall(scene.right.size(), CV_8UC1, cv::Scalar(120));
  r = pipeline->run(scene.left, wall);
  REQUIRE(r.ok);
  CHECK(r.labels.empty());
  const auto reasons = dropped_here(r);
  REQUIRE(reasons.size() == 1);
  CHECK_THAT(reasons[0], Catch::Contains("left image only"));
}

// Bench scene 19 of seed 1 (paper geometry), label 4: 79 x 48 mm, 46 x 28 px, the detector's
// quads within 1.2 px of the truth in both images, but one image's edge fit took another edge,
// 3-4 px off, for one side. Two corner pairs then broke the epipolar constraint, and the full-band
// fit from the other image's outline took the same edge again; the narrow band does not.
TEST_CASE("pipeline: a side fitted to a nearby edge is found again in the narrow band",
          "[pipeline][end_to_end]") {
  check_bench_label(1019, 4);
}

// Bench scene 16 of seed 1 (paper geometry), label 8: 71 x 43 mm, 36 x 30 px, tilted 49 degrees,
// the detector's quads within 1.4 px of the truth in both images, one right side weak. Its nine
// feature matches make a plane that carried the left outline 18 px from the right one, outside
// the narrow band; the plane of the four stereo corners carries it within it.
TEST_CASE("pipeline: an outline the feature plane carries astray is found through its corners",
          "[pipeline][end_to_end]") {
  check_bench_label(1016, 8);
}

// Bench scene 1 of seed 1 (paper geometry), label 2: 66 x 38 mm, 33 x 22 px, a cut corner. Ten
// features and three consistent corners made a start plane some 40 degrees off; the photometric
// refinement converged to 1.1 grey levels RMS from it but was refused for turning the normal more
// than 25 degrees, and the label went out on the start plane, 17 mm off: a false positive and a
// miss in one.
TEST_CASE("pipeline: the photometric refinement may turn a far label's plane by 40 degrees",
          "[pipeline][end_to_end]") {
  check_bench_label(1001, 2);
}

// Bench scene 19 of seed 2 (paper geometry), label 3: 64 x 46 mm, 39 x 30 px, the detector's quads
// within 1.3 px of the truth in both images. One corner pair was 2.8 px off its epipolar line;
// finding the weak right side again moved a second corner by 1.4 px, and two pairs off dropped the
// label. The inconsistent pairs are now mended after the weak-side refind as before it.
TEST_CASE("pipeline: corner pairs a weak-side refind puts off their epipolar lines are mended",
          "[pipeline][end_to_end]") {
  check_bench_label(2019, 3);
}

// Bench scene 11 of seed 1 (paper geometry), label 10: 61 x 37 mm, 42 x 27 px, one corner cut, the
// same corner cut by both images' detectors. The outline found again from the other image had a
// side leading to the chamfer at 0.43 edge support: short by the chamfer, not hidden.
TEST_CASE("pipeline: the sides at a corner both images cut may be short by the chamfer",
          "[pipeline][end_to_end]") {
  check_bench_label(1011, 10);
}

// Bench scene 2 of seed 2 (paper geometry), label 0: 104 x 83 mm, 41 x 47 px, tilted 60 degrees.
// Its far side was edge along 0.83 and 0.84 of its length in the two images, just under the weak
// bar, with the misses spread along it and none in a gap: the same side weak in both images, and
// dropped as hidden in both views.
TEST_CASE("pipeline: a side both images show nearly whole is not taken for an occluded one",
          "[pipeline][end_to_end]") {
  check_bench_label(2002, 0);
}

// Bench scene 1 of seed 4 (paper geometry), label 12: a box's corner over one corner of the label.
// The side that leads there is edge along 0.72 and 0.77 of it in the two images, but over its last
// quarter there is no edge at all: it is hidden, and the label is not fully visible.
TEST_CASE("pipeline: a side whose end is hidden in both images drops the label",
          "[pipeline][end_to_end]") {
  check_bench_label_not_reported(RigGeometry::paper(), 4001, 12);
}

// Bench scene 6 of seed 2 and scene 12 of seed 6 (paper geometry), labels 10 and 6: 68 x 55 and
// 108 x 60 mm, 12 and 20 % hidden in the left image by a box whose corner the detectors took for a
// chamfer. Tracked as outlines with a cut corner, their corner pairs were off their epipolar
// lines as found, and the tracks' plane carried the outlines onto consistent ones: reported 10.1
// and 10.4 mm off, 85 x 67 and 90 x 81 mm. Such a pair is left to SIFT.
TEST_CASE("pipeline: a cut corner whose corner pairs are off their epipolar lines is not tracked",
          "[pipeline][end_to_end]") {
  check_bench_label_not_reported(RigGeometry::paper(), 2006, 10);
  check_bench_label_not_reported(RigGeometry::paper(), 6012, 6);
}

// Bench scene 11 of seed 7 (close geometry), label 0: a box over one of its corners, so it is not
// reported; a bright disc in a dark square of its print, 20 mm across, was. The edge refiner
// finds no straight side on a disc, in either image; such an outline fell back to the detector's
// corners and went on as a whole one.
TEST_CASE("pipeline: an outline without four straight edges in either image is not a label",
          "[pipeline][end_to_end]") {
  check_bench_label_not_reported(RigGeometry::close(), 7011, 0);
}

// Bench scenes 4 of seeds 2 and 6 (paper geometry): labels 19 and 1, 33 x 30 and 30 x 32 px,
// paper hardly brighter than their boxes. The edge refiner leaves three or four of their sides
// weak in the left image, and the right image's nearest outlines are their boxes' (18-24 px off).
// The outline was dropped, and the box's outline, found again in the left image where nothing else
// stood, was reported for the label: 9 and 12 mm off, 117 x 104 and 121 x 106 mm for 72 x 49 and 85
// x 53. No label of its box's size may be reported there now.
TEST_CASE("pipeline: a label hardly brighter than its box is not reported as its box",
          "[pipeline][end_to_end]") {
  const std::pair<std::uint64_t, size_t> cases[] = {{2004, 19}, {6004, 1}};
  for (const auto& [scene_seed, label] : cases) {
    TruthLabel truth;
    const PipelineResult r = run_bench_scene(RigGeometry::paper(), scene_seed, label, true, truth);
    for (const auto& l : r.labels) {
      if (cv::norm(l.centroid_mm - truth.pose.centroid_mm) > 0.5 * truth.pose.long_side_mm)
        continue;
      INFO("scene " << scene_seed << ": reported " << l.long_side_mm << " x " << l.short_side_mm
                    << " mm for " << truth.pose.long_side_mm << " x " << truth.pose.short_side_mm);
      CHECK(l.long_side_mm < 1.25 * truth.pose.long_side_mm);
      CHECK(l.short_side_mm < 1.25 * truth.pose.short_side_mm);
    }
  }
}

// Bench scene 10 of seed 8 (paper geometry), label 8: 80 x 61 mm, a printed frame and dense text,
// on its box. Its left outline was right (0.8 px), its right one on another edge 10 px off; the
// photometric refinement aligned the two images on no plane, started from the features' or from
// the corners', and the label went out on the plane it had: 65.7 mm off, 115 x 60 mm. Whatever is
// reported inside its left outline now is the label, where it is.
TEST_CASE("pipeline: a pair the two images align on no plane is not reported",
          "[pipeline][end_to_end]") {
  TruthLabel truth;
  const PipelineResult r = run_bench_scene(RigGeometry::paper(), 8010, 8, true, truth);
  const std::vector<cv::Point2f> outline = left_outline(truth);
  for (const auto& l : r.labels) {
    if (cv::pointPolygonTest(outline, left_centroid(l), false) < 0) continue;
    INFO("reported " << l.long_side_mm << " x " << l.short_side_mm << " mm at " << l.centroid_mm);
    CHECK(found_for(l, truth));
  }
}

// Bench scene 8 of seed 9 (close geometry), label 5: 62 x 32 mm with a cut corner, its box running
// off the image. Its own region is notched by the print at the chamfer (solidity 0.63), so no
// detector quad in the left image; the search inside its box's region finds it with its cut
// corner, which until 24 Dec 2026 was dropped there as possibly a box over the corner. At 0.85 m
// with a 100 mm baseline the right image tells: the chamfer and both sides leading to it are
// where the label's plane puts them. Likewise bench scene 19 of seed 2, label 10 (73 x 55 mm, its
// corner cut), which in the left image only the search inside its box's region finds.
TEST_CASE(
    "pipeline: a cut-corner label found inside its box's region is reported where the rig "
    "can tell",
    "[pipeline][end_to_end]") {
  check_bench_label(9008, 5, RigGeometry::close());
  check_bench_label(2019, 10, RigGeometry::close());
}

// Bench scene 12 of seed 4 (close geometry), label 7: a closer box over a third of it. The search
// inside the box's region finds the rest of its paper as an outline with a cut corner, one side of
// it the box's edge: 8 px off where the label's plane puts it in the other image. And bench scene
// 12 of seed 8 (paper geometry), label 13: the same case at 1.5 m with a 50 mm baseline, where a
// box 60 mm closer adds 1.3 px of disparity, too little to tell its edge from a chamfer. Both were
// reported (6.5 and 4.8 mm off) while the search kept such outlines without these tests.
TEST_CASE(
    "pipeline: a box over a label's corner, taken for a cut corner inside a region, is not "
    "reported",
    "[pipeline][end_to_end]") {
  check_bench_label_not_reported(RigGeometry::close(), 4012, 7);
  check_bench_label_not_reported(RigGeometry::paper(), 8012, 13);
}

// Bench scenes at the paper geometry whose labels are hardly brighter than their boxes, each
// whole in both images; the right camera's wider blur leaves a side weak there, and the right
// outline, found again from the left, was not whole at the edge refiner's gradient floor:
// - scene 10 of seed 1, label 6 (58 x 44 px): its sides came out at 0.44-0.66 of edge support
//   (0.7 needed), and 0.79-0.93 at a floor of 6 grey levels a px;
// - scene 12 of seed 2, label 1 (70 x 47 px): the right detector took a faint corner for a cut
//   one; the left outline, carried over, has none;
// - scene 13 of seed 7, label 14 (33 x 40 px): one side at 0.66-0.69 at either floor, its edge
//   points scattered by the faint step; 0.75 px around the line holds them.
TEST_CASE("pipeline: a faint side weak in one image only is found again at a lower floor",
          "[pipeline][end_to_end]") {
  check_bench_label(1010, 6);
  check_bench_label(2012, 1);
  check_bench_label(7013, 14);
}

// Bench scenes at the close geometry whose labels the detector outlined with one corner 10-36 px
// out, where the label's region ran into its light box, in both images; none has a cut corner:
// - scene 5 of seed 5, label 2 (97 x 62 px, tilted 17 degrees, on a box nearly as bright);
// - scene 14 of seed 7, label 5, and scene 2 of seed 6, label 6: the stray corner taken for a cut
//   one in both images.
TEST_CASE("pipeline: an outline with one corner astray is fitted from its other three",
          "[pipeline][end_to_end]") {
  for (const auto& [scene, label] :
       {std::pair<std::uint64_t, size_t>{5005, 2}, {7014, 5}, {6002, 6}}) {
    INFO("bench scene " << scene << ", label " << label);
    CHECK_FALSE(check_bench_label(scene, label, RigGeometry::close()).cut_corner);
  }
}

// Bench scene 1 of seed 1 and scene 6 of seed 10 (paper geometry), labels 5 and 8: each lies a
// few pixels inside one edge of its box, the box on the bin's darker floor, and one side of each
// outline came out on the box's edge (14 and 11 mm too wide, 4.5 and 5.3 mm off).
TEST_CASE("pipeline: a label close to its box's edge keeps its own outline",
          "[pipeline][end_to_end]") {
  for (const auto& [scene, label] : {std::pair<std::uint64_t, size_t>{1001, 5}, {10006, 8}}) {
    INFO("bench scene " << scene << ", label " << label);
    check_bench_label(scene, label);
  }
}

// Bench scenes 6 of seeds 3 and 6 (close geometry), labels 0 and 10: each with a cut corner that
// the right image's detector found, and no outline of it in the left image (the first is 156 x 35
// px there, over the detector's aspect bar of 4; of the second the left detector gave a piece of
// its print, 81 px off). A cut corner seen in one image only was never looked for in the other.
TEST_CASE("pipeline: a cut-corner label found in one image only is looked for in the other",
          "[pipeline][end_to_end]") {
  for (const auto& [scene, label] : {std::pair<std::uint64_t, size_t>{3006, 0}, {6006, 10}}) {
    INFO("bench scene " << scene << ", label " << label);
    CHECK(check_bench_label(scene, label, RigGeometry::close()).cut_corner);
  }
}

// Bench scenes 1 and 16 of seed 7 (paper geometry), labels 14 and 0: a closer box over a corner of
// each, in both images, taken for a chamfer. Their outlines, carried into the other image, came
// out whole at the faint pass's lower floor along the box's texture, and each was reported with a
// cut corner (32 and 7.6 mm off) while that pass also started from outlines with a cut corner.
TEST_CASE("pipeline: a box over a label's corner is not found again at the faint pass's floor",
          "[pipeline][end_to_end]") {
  check_bench_label_not_reported(RigGeometry::paper(), 7001, 14);
  check_bench_label_not_reported(RigGeometry::paper(), 7016, 0);
}

// Bench scenes 11 of seed 4 and 6 of seed 10 (close geometry), labels 5 and 8: a closer box clips
// a corner of each (8 and 82 of its pixels hidden in the left image). Each was reported within
// 0.03 mm, as a label seen whole, which it is not: the box over it is what a gripper meets. The
// occlusion check's quarters cannot see so small a sliver; the band along the outline does.
TEST_CASE("pipeline: a label a closer box just clips is not reported", "[pipeline][end_to_end]") {
  check_bench_label_not_reported(RigGeometry::close(), 4011, 5);
  check_bench_label_not_reported(RigGeometry::close(), 10006, 8);
}

// Bench scenes 4, 8 and 17 of seed 2 (paper geometry) with the right camera far less sharp than
// the left (blur 0.5 and 1.2 px against the bench's 0.6 and 0.8). The edge refiner places an
// outline further out the blurrier its image, so the two outlines of each label were apart by up
// to 0.5 px: these six labels were dropped (corner pairs off their epipolar lines, no plane, no
// right-angled outline, the occlusion check). With the left image smoothed to the right's blur
// for the outlines and after, each is reported.
TEST_CASE("pipeline: cameras focused differently have their blur matched",
          "[pipeline][end_to_end]") {
  SceneOptions so;
  so.blur_sigma_left = 0.5;
  so.blur_sigma_right = 1.2;
  const std::vector<std::pair<std::uint64_t, std::vector<size_t>>> found{
      {2004, {16}}, {2008, {2, 15}}, {2017, {11, 14, 17}}};
  double outward = 0;
  int corners = 0;
  for (const auto& [scene_seed, labels] : found) {
    Scene scene;
    const PipelineResult r = check_bench_labels(scene_seed, labels, so, &scene);
    // The outlines' blur: about the rendered blur, with the pixel's own area and the sampling.
    CHECK(r.left_blur_px == Approx(0.5).margin(0.3));
    CHECK(r.right_blur_px == Approx(1.2).margin(0.3));
    CHECK(r.blur_matched);
    int n = 0;
    outward += mean_outward_left_px(r, scene, n) * n;
    corners += n;
  }
  // The left corners come from the image as taken, not the smoothed one, where the refiner's
  // outward shift is larger: over these labels' own outlines 0.17 px with the corners fitted again
  // on the image as taken, 0.32 px with the smoothed image's.
  REQUIRE(corners >= 60);
  CHECK(outward / corners < 0.25);
}

// At the bench's blur (0.6 and 0.8 px) the images are taken as they are: the sharper one lacks
// less blur than smoothing pays for.
TEST_CASE("pipeline: cameras focused alike are not smoothed", "[pipeline][end_to_end]") {
  const PipelineResult r = check_bench_labels(2004, {16}, SceneOptions{});
  CHECK(r.left_blur_px == Approx(0.6).margin(0.3));
  CHECK(r.right_blur_px == Approx(0.8).margin(0.3));
  CHECK(r.left_blur_px < r.right_blur_px);
  CHECK_FALSE(r.blur_matched);
}
