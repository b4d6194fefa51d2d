// SPDX-License-Identifier: Apache-2.0
// Unit tests of the pipeline stages on images and data drawn here with known truth.
#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "pipeline/best_label.hpp"
#include "pipeline/edge_refiner.hpp"
#include "pipeline/label_detector.hpp"
#include "pipeline/label_matcher.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/reconstruction.hpp"
#include "pipeline/result_json.hpp"
#include "tests/support/scene_renderer.hpp"

using namespace labelpose;

namespace {

// Dark noisy background, a mid-grey box top, a white printed label: the detector's real case.
cv::Mat draw_scene(const std::vector<cv::Point2f>& label, const std::vector<cv::Point2f>* box,
                   std::uint64_t seed, cv::Size size = {640, 480}) {
  const int ss = 8;  // supersampled drawing, then area-averaged: anti-aliased edges
  cv::Mat big(size.height * ss, size.width * ss, CV_8UC1, cv::Scalar(50));
  auto scaled = [&](const std::vector<cv::Point2f>& pts) {
    std::vector<cv::Point> out;
    for (const auto& p : pts)
      out.emplace_back(cvRound((p.x + 0.5f) * ss - 0.5f), cvRound((p.y + 0.5f) * ss - 0.5f));
    return out;
  };
  if (box != nullptr) cv::fillConvexPoly(big, scaled(*box), cv::Scalar(120));
  cv::fillConvexPoly(big, scaled(label), cv::Scalar(225));
  // Print: a few dark rows inside the label.
  cv::Point2f c(0, 0);
  for (const auto& p : label) c += p * (1.0f / label.size());
  for (int r = -2; r <= 2; ++r) {
    const cv::Point2f a = c + cv::Point2f(-12, 6.0f * r), b = c + cv::Point2f(12, 6.0f * r);
    cv::line(big, cv::Point(cvRound(a.x * ss), cvRound(a.y * ss)),
             cv::Point(cvRound(b.x * ss), cvRound(b.y * ss)), cv::Scalar(40), 2 * ss);
  }
  cv::Mat img;
  cv::resize(big, img, size, 0, 0, cv::INTER_AREA);
  cv::Mat noise(size, CV_16SC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, 2.0);
  cv::Mat img16;
  img.convertTo(img16, CV_16SC1);
  img16 += noise;
  img16.convertTo(img, CV_8UC1);
  return img;
}

std::vector<cv::Point2f> rotated_rect(cv::Point2f c, float w, float h, float deg) {
  const float a = deg * static_cast<float>(CV_PI) / 180.0f;
  const cv::Point2f u(std::cos(a), std::sin(a)), v(-std::sin(a), std::cos(a));
  return {c - u * (w / 2) - v * (h / 2), c + u * (w / 2) - v * (h / 2),
          c + u * (w / 2) + v * (h / 2), c - u * (w / 2) + v * (h / 2)};
}

double nearest(const std::array<cv::Point2d, 4>& corners, cv::Point2f p) {
  double best = 1e300;
  for (const auto& c : corners) best = std::min(best, std::hypot(c.x - p.x, c.y - p.y));
  return best;
}

StereoCalibration simple_rig() {
  StereoCalibration c;
  c.M1 = cv::Matx33d(1000, 0, 640, 0, 1000, 480, 0, 0, 1);
  c.M2 = c.M1;
  c.T = cv::Vec3d(-50, 0, 0);
  c.image_width = 1280;
  c.image_height = 960;
  return c;
}

}  // namespace

TEST_CASE("detector finds a printed label on its box to sub-pixel accuracy", "[pipeline]") {
  const auto label = rotated_rect({300, 240}, 140, 90, 17);
  const auto box = rotated_rect({305, 245}, 200, 140, 17);
  const cv::Mat img = draw_scene(label, &box, 1);
  LabelDetector det(DetectionOptions{});
  const LabelDetections d = det.detect(img);
  REQUIRE(d.quads.size() == 1);
  LabelQuad q = d.quads[0];
  // Detection-resolution corners: pixel level at half resolution, the label and not its box.
  for (const auto& p : label) CHECK(nearest(q.corners_px, p) < 4.0);
  refine_corners_subpix(img, q, 5);
  for (const auto& p : label) CHECK(nearest(q.corners_px, p) < 0.35);
  CHECK_FALSE(q.cut_corner);
}

// The largest distance from a truth corner to the nearest corner of `q`.
double corner_gap(const LabelQuad& q, const std::array<cv::Point2d, 4>& truth) {
  double worst = 0;
  for (const auto& c : truth) {
    worst = std::max(worst, nearest(q.corners_px,
                                    cv::Point2f(static_cast<float>(c.x), static_cast<float>(c.y))));
  }
  return worst;
}

// The detected quad that fits the truth best (smallest corner_gap), nullptr when there is none.
const LabelQuad* best_quad(const LabelDetections& d, const std::array<cv::Point2d, 4>& truth) {
  const LabelQuad* best = nullptr;
  double best_gap = 1e300;
  for (const auto& q : d.quads) {
    const double gap = corner_gap(q, truth);
    if (gap < best_gap) {
      best_gap = gap;
      best = &q;
    }
  }
  return best;
}

// corner_gap of the detected quad that fits the truth best.
double quad_gap(const LabelDetections& d, const std::array<cv::Point2d, 4>& truth) {
  const LabelQuad* q = best_quad(d, truth);
  return q != nullptr ? corner_gap(*q, truth) : 1e300;
}

// Truth label `index` of a rendered scene; the detector tests below need it fully visible.
const testing::TruthLabel& visible_label(const testing::Scene& scene, size_t index) {
  REQUIRE(scene.labels.size() > index);
  REQUIRE(scene.labels[index].fully_visible);
  return scene.labels[index];
}

// A bench scene (`seed` as bench_pipeline's seed * 1000 + scene) and the default detector's
// quads in both of its images.
struct DetectedScene {
  testing::Scene scene;
  LabelDetections left, right;
};
DetectedScene detect_bench_scene(const testing::RigGeometry& rig, std::uint64_t seed) {
  DetectedScene d{testing::render_scene(rig, testing::SceneOptions{}, seed), {}, {}};
  LabelDetector det(DetectionOptions{});
  d.left = det.detect(d.scene.left);
  d.right = det.detect(d.scene.right);
  return d;
}

// Rendered cases from the benchmark (paper geometry, scene seed 1004), on their boxes; each is
// found at detection resolution, its corners within 4 px (its box's are 10+ px away).
TEST_CASE("detector finds densely printed labels inside their boxes", "[pipeline]") {
  const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::paper(), 1004);

  // Label 4 in the right image: a printed frame close to its outline and dense print. MSER gives
  // the box and pieces of the paper; halfway between the box's level and the paper's bright end
  // the narrow paper margin breaks up, so the label is looked for again at a lower threshold.
  const auto& framed = visible_label(scene, 4);
  CHECK(quad_gap(right, framed.pose.corners_right_px) < 4.0);

  // Label 2, 45 x 28 px at 1.67 m, print over most of it: MSER at half resolution gives its box
  // and nothing inside, so the box is the only quad there. The look inside every kept quad must
  // then find the paper at the lower threshold too (0.5 of the way from the box's level leaves
  // the print as a hole that breaks the paper's outline). Its box's corners are 18-23 px away.
  const auto& alone = visible_label(scene, 2);
  CHECK(quad_gap(left, alone.pose.corners_left_px) < 4.0);
  CHECK(quad_gap(right, alone.pose.corners_right_px) < 4.0);
}

// Scene seed 1010 (paper geometry), two densely printed labels on their boxes.
TEST_CASE("detector finds scene 1010's densely printed labels inside their boxes", "[pipeline]") {
  const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::paper(), 1010);

  // Label 6: a thin printed frame round dense text and a barcode. At 0.35 of the way from the
  // box's level to the paper's the frame breaks and the outline runs into the print; at 0.25 it
  // holds in the left image. In the right, blurrier camera it still breaks; paper and print
  // together hold there, and the label's bright end (not most of it: the print greys it) stands
  // out from its box. The box's corners are 16 px from the label's.
  const auto& framed = visible_label(scene, 6);
  CHECK(quad_gap(left, framed.pose.corners_left_px) < 4.0);
  // 4.3 px: a threshold's outline in the blurrier camera; the edge refiner takes it from there.
  CHECK(quad_gap(right, framed.pose.corners_right_px) < 5.0);

  // Label 12: 73 x 55 mm, 47 x 27 px, tilted 50 degrees, a barcode along one long side and a dark
  // block at a corner, each with a paper margin of a pixel or two that the blur greys to within a
  // few levels of the box. Paper alone, at every threshold, is notched there and fails the
  // solidity test; paper and print together against the cardboard give the label's outline. The
  // box's corners are 18 px from the label's.
  const auto& barcode = visible_label(scene, 12);
  CHECK(quad_gap(left, barcode.pose.corners_left_px) < 4.0);
  CHECK(quad_gap(right, barcode.pose.corners_right_px) < 4.0);
}

// Densely printed labels whose box gives no quad (paper geometry): the label's paper falls apart
// at detection resolution, and there is no box quad to look inside, so the label is looked for
// inside the box's region itself.
TEST_CASE("detector finds a densely printed label on a box whose region is no quad", "[pipeline]") {
  // Scene seed 2001, label 4: its box runs off the bottom of the image. MSER gives a blank
  // corner of the paper as a quad of its own (half the label: 49 px off left, 52 px right); the
  // label found in the box's region replaces that piece.
  {
    const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::paper(), 2001);
    const auto& cut_off = visible_label(scene, 4);
    CHECK(quad_gap(left, cut_off.pose.corners_left_px) < 4.0);
    CHECK(quad_gap(right, cut_off.pose.corners_right_px) < 4.0);
  }
  // Scene seed 3018, label 4: a printed frame and dense text, on a box whose top joins the next
  // box's (the same cardboard grey) in one region. The nearest quad was 141 px off.
  {
    const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::paper(), 3018);
    const auto& merged = visible_label(scene, 4);
    CHECK(quad_gap(left, merged.pose.corners_left_px) < 4.0);
  }
}

// Boxes of one grey merge into one region that is no quad, each box with its label; the search
// inside the region found the largest paper only (close geometry). Bench scene 4015, label 7
// (84 x 47 px, a printed frame and a barcode): its box joins another box's top and runs into the
// image's top edge, and the label found there was another, 160 px away. Bench scene 8001, label
// 13 (109 x 81 px): in the left image the label found in its region was one already known, 260 px
// away; the right image had no quad of it either.
TEST_CASE("detector finds each label on boxes whose tops merge into one region", "[pipeline]") {
  {
    const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::close(), 4015);
    CHECK(quad_gap(left, visible_label(scene, 7).pose.corners_left_px) < 4.0);
  }
  {
    const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::close(), 8001);
    const auto& truth = visible_label(scene, 13);
    CHECK(quad_gap(left, truth.pose.corners_left_px) < 4.0);
    CHECK(quad_gap(right, truth.pose.corners_right_px) < 4.0);
  }
}

// Scene seed 7012 (close geometry), label 10: 81 x 47 px on a box brighter than the boxes around
// it, all in one region. Searched again after the largest paper there, the region gave the box
// (with a cut corner, 56 px off), and the label inside it was then no longer new. The box, looked
// inside as any quad, gives its label.
TEST_CASE("detector takes a box found in a region again for the label on it", "[pipeline]") {
  const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::close(), 7012);
  const auto& truth = visible_label(scene, 10);
  const LabelQuad* found = best_quad(left, truth.pose.corners_left_px);
  REQUIRE(found != nullptr);
  CHECK(corner_gap(*found, truth.pose.corners_left_px) < 4.0);
  CHECK_FALSE(found->cut_corner);
}

// Scene seed 7002 (close geometry), label 4: 129 x 73 mm with a cut corner, on its box. The paper
// inside the box comes out as a pentagon whose chamfer is 33 px against 37 px for the rest of the
// short side it cuts (tilted, that side foreshortens more than the chamfer): over the 0.75 a
// quad's chamfer may have, and the box (its corners 40 px from the label's) went on as the label.
TEST_CASE("detector finds a cut-corner label with a long chamfer inside its box", "[pipeline]") {
  const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::close(), 7002);
  const auto& truth = visible_label(scene, 4);
  REQUIRE(truth.pose.cut_corner);
  const LabelQuad* found = best_quad(left, truth.pose.corners_left_px);
  REQUIRE(found != nullptr);
  CHECK(corner_gap(*found, truth.pose.corners_left_px) < 4.0);
  CHECK(found->cut_corner);
}

// Scene seed 3010 (close geometry), label 9: 119 x 67 mm with a cut corner, on a box that the
// image shows at a slant and turned by 45 degrees (220 x 64 px, its bounding box 189 x 199 px).
// The band just inside the box's outline, read as the box's own level, was 0.08 of the bounding
// box wide (15 px a side, half the box's width) and held much of the label's paper: the paper
// stood 15 grey levels over it, under the 25 (min_contrast) at which a chamfer may be as long as
// the side it cuts, so the paper pentagon was refused and the box went on as the label, 9.9 mm
// off. With the band at most 0.16 of the box's own shorter side (10 px) the paper stands 33 (left)
// and 27 (right) grey levels over it.
TEST_CASE("detector finds a cut-corner label inside a box turned in the image", "[pipeline]") {
  const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::close(), 3010);
  const auto& truth = visible_label(scene, 9);
  REQUIRE(truth.pose.cut_corner);
  for (const auto* found : {best_quad(left, truth.pose.corners_left_px),
                            best_quad(right, truth.pose.corners_right_px)}) {
    REQUIRE(found != nullptr);
    CHECK(found->cut_corner);
  }
  // The box's corners are 43 px from the label's. 4.8 px in the right image: a threshold's
  // outline; the edge refiner takes it from there.
  CHECK(quad_gap(left, truth.pose.corners_left_px) < 4.0);
  CHECK(quad_gap(right, truth.pose.corners_right_px) < 6.0);
}

// Quads of `d` around the point `at` (a label's centre) at least `factor` times `area_px` (the
// label's area): boxes around the label.
int quads_around(const LabelDetections& d, const cv::Point2d& at, double area_px, double factor) {
  int n = 0;
  for (const auto& q : d.quads) {
    const std::vector<cv::Point2f> poly(q.corners_px.begin(), q.corners_px.end());
    if (cv::pointPolygonTest(poly, cv::Point2f(at), false) > 0 && q.area_px >= factor * area_px)
      ++n;
  }
  return n;
}

// Scene seed 7003 (paper geometry), label 7: 107 x 58 mm, 51 x 31 px, tilted 55 degrees. In the
// right image no label was made out on its box, whose outline has cardboard all along it and paper
// inside: the box (162 x 103 mm) went on as the label, and the pipeline reported it 10.3 mm off.
// Such a quad is a box, not a label, with a cut corner or without. A quad on a box darker than it
// is the label itself even when its band is dark: scene seed 7012, label 0 (43 x 24 px), printed
// with a frame line close to its outline, was lost when every such quad was dropped.
TEST_CASE("detector reports no box for a label it cannot make out", "[pipeline]") {
  {
    const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::paper(), 7003);
    const auto& truth = visible_label(scene, 7);
    cv::Point2d centre(0, 0);
    for (const auto& p : truth.pose.corners_right_px) centre += 0.25 * p;
    const double area = std::abs(polygon_area(truth.pose.corners_right_px));
    CHECK(quads_around(right, centre, area, 1.6) == 0);
  }
  {
    const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::paper(), 7012);
    const auto& framed = visible_label(scene, 0);
    CHECK(quad_gap(left, framed.pose.corners_left_px) < 4.0);
  }
}

// Dim labels on bright, unevenly lit box tops: a threshold between the box's level and the
// paper's cuts through the box top where it is brighter and through the paper where it is darker,
// so no paper outline came out at any level, and the label was missed or reported as its box.
// Found once the box top's shading (a plane fitted to its band's grey) is taken out.
TEST_CASE("detector finds a dim label on an unevenly lit box", "[pipeline]") {
  {
    // Scene seed 4013 (paper geometry), label 12: 65 x 41 mm, 48 x 31 px; the nearest left quad
    // was 137 px off. (In the right image it is still missed; the pipeline finds it there again
    // from the left outline.)
    const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::paper(), 4013);
    const auto& dim = visible_label(scene, 12);
    CHECK(quad_gap(left, dim.pose.corners_left_px) < 4.0);
  }
  {
    // Scene seed 1010 (close geometry), label 7: 73 x 55 mm with a cut corner, 84 x 48 px; the
    // nearest left quad was 177 px off. Now a quad within 10 px of the truth's corners (8.8 px:
    // the detector closes the chamfer as a corner; the pipeline's edge fit takes it from there,
    // and the bench reports the label with its own outline).
    const auto [scene, left, right] = detect_bench_scene(testing::RigGeometry::close(), 1010);
    const auto& dim = visible_label(scene, 7);
    REQUIRE(dim.pose.cut_corner);
    CHECK(quad_gap(left, dim.pose.corners_left_px) < 10.0);
  }
}

// A quad must be brighter than its ring, so MSER's dark regions give no label: skipping that
// pass leaves the quads as they were (to a thousandth of a pixel: which of a label's nested
// regions is processed can change) and only drops regions (a scene of each geometry).
TEST_CASE("detector: the bright regions alone give the quads both passes give", "[pipeline]") {
  const std::pair<testing::RigGeometry, std::uint64_t> cases[] = {
      {testing::RigGeometry::paper(), 1003}, {testing::RigGeometry::close(), 7003}};
  for (const auto& [rig, seed] : cases) {
    const auto scene = testing::render_scene(rig, testing::SceneOptions{}, seed);
    LabelDetector bright(DetectionOptions{}, MserRegions::bright);
    LabelDetector both(DetectionOptions{}, MserRegions::both);
    for (const cv::Mat* img : {&scene.left, &scene.right}) {
      const LabelDetections b = bright.detect(*img);
      const LabelDetections a = both.detect(*img);
      CHECK(b.regions < a.regions);
      REQUIRE(b.quads.size() == a.quads.size());
      REQUIRE_FALSE(b.quads.empty());
      for (const auto& q : a.quads) CHECK(quad_gap(b, q.corners_px) < 1e-3);
    }
  }
}

// Bench scenes 8 of seed 9 and 12 of seed 4 (close geometry): the search inside a region that
// gives no quad finds a label with a cut corner (label 5, a real chamfer; label 7, a box over its
// corner). The fast method gets such quads marked, for the pipeline's stereo tests; the
// paper-faithful method, which has none, gets the quads of the other mode without them (until
// 5a1d24a it got them too and reported them).
TEST_CASE("detector: cut corners found inside a region are marked or dropped by mode",
          "[pipeline]") {
  for (const std::uint64_t seed : {9008u, 4012u}) {
    const auto scene =
        testing::render_scene(testing::RigGeometry::close(), testing::SceneOptions{}, seed);
    LabelDetector mark(DetectionOptions{}, MserRegions::bright, RegionCutCorners::mark);
    LabelDetector drop(DetectionOptions{}, MserRegions::bright, RegionCutCorners::drop);
    int marked = 0;
    for (const cv::Mat* img : {&scene.left, &scene.right}) {
      const LabelDetections m = mark.detect(*img);
      const LabelDetections d = drop.detect(*img);
      std::vector<const LabelQuad*> kept;
      for (const auto& q : m.quads) {
        if (q.cut_unconfirmed) {
          ++marked;
          CHECK(q.cut_corner);
        } else {
          kept.push_back(&q);
        }
      }
      INFO("scene " << seed);
      REQUIRE(d.quads.size() == kept.size());
      for (const auto& q : d.quads) {
        CHECK_FALSE(q.cut_unconfirmed);
        CHECK(quad_gap(m, q.corners_px) < 1e-3);
      }
    }
    INFO("scene " << seed);
    CHECK(marked > 0);
  }
}

TEST_CASE("detector drops a label touching the image border", "[pipeline]") {
  const auto label = rotated_rect({40, 240}, 140, 90, 10);  // left part outside the image
  const cv::Mat img = draw_scene(label, nullptr, 2);
  LabelDetector det(DetectionOptions{});
  const LabelDetections d = det.detect(img);
  CHECK(d.quads.empty());
  CHECK(d.rejected_border + d.rejected_shape > 0);
}

TEST_CASE("detector reports a cut-corner label as its full rectangle", "[pipeline]") {
  const auto rect = rotated_rect({320, 240}, 160, 100, -8);
  // Chamfer: corner 2 cut off 25 px along both sides.
  const cv::Point2f c2 = rect[2];
  const cv::Point2f to1 = (rect[1] - c2) * (25.0f / static_cast<float>(cv::norm(rect[1] - c2)));
  const cv::Point2f to3 = (rect[3] - c2) * (25.0f / static_cast<float>(cv::norm(rect[3] - c2)));
  const std::vector<cv::Point2f> pentagon{rect[0], rect[1], c2 + to1, c2 + to3, rect[3]};
  const cv::Mat img = draw_scene(pentagon, nullptr, 3);
  LabelDetector det(DetectionOptions{});
  const LabelDetections d = det.detect(img);
  REQUIRE(d.quads.size() == 1);
  const LabelQuad& q = d.quads[0];
  CHECK(q.cut_corner);
  REQUIRE(q.cut_index >= 0);
  for (const auto& p : rect) CHECK(nearest(q.corners_px, p) < 4.0);
  const cv::Point2d cut = q.corners_px[q.cut_index];
  CHECK(std::hypot(cut.x - c2.x, cut.y - c2.y) < 4.0);
  // The line fits along the sides then put the missing corner where the sides meet.
  const cv::Matx33d M(1000, 0, 320, 0, 1000, 240, 0, 0, 1);
  const QuadRefinement r =
      refine_quad_edges(img, q.corners_px, M, cv::Mat::zeros(1, 5, CV_64F), EdgeRefinerOptions{});
  REQUIRE(r.ok);
  for (const auto& p : rect) CHECK(nearest(r.corners_px, p) < 0.5);
}

// SIFT's contrast test: response (|DoG| at the extremum) times the 3 layers per octave against
// the threshold, 0.04 first and a third of it when that finds too few.
TEST_CASE("label features: the low contrast threshold only when the high one finds too few",
          "[pipeline]") {
  const auto scene =
      testing::render_scene(testing::RigGeometry::close(), testing::SceneOptions{}, 7001);
  LabelDetector det(DetectionOptions{});
  const LabelDetections d = det.detect(scene.left);
  REQUIRE_FALSE(d.quads.empty());
  int checked = 0, with_weak = 0;
  for (const auto& q : d.quads) {
    MatchingOptions few;
    few.min_features_per_label = 4;
    const LabelFeatures strong = extract_label_features(scene.left, q, few);
    MatchingOptions many;
    many.min_features_per_label = many.max_features_per_label;
    const LabelFeatures all = extract_label_features(scene.left, q, many);
    REQUIRE(strong.descriptors.rows == static_cast<int>(strong.keypoints.size()));
    REQUIRE(all.descriptors.rows == static_cast<int>(all.keypoints.size()));
    if (static_cast<int>(strong.keypoints.size()) < few.min_features_per_label) continue;
    ++checked;
    for (const auto& k : strong.keypoints) CHECK(k.response * 3 >= 0.04f);
    int weak = 0;
    for (const auto& k : all.keypoints) weak += k.response * 3 < 0.04f ? 1 : 0;
    // The low threshold's keypoints come in where the strongest max_features_per_label of the
    // whole crop (SIFT keeps those before it applies the mask) leave room for them.
    if (weak > 0) ++with_weak;
    CHECK(all.keypoints.size() >= strong.keypoints.size());
    // Each strong keypoint is among all, with the same descriptor.
    for (size_t i = 0; i < strong.keypoints.size(); ++i) {
      int same = -1;
      for (size_t j = 0; j < all.keypoints.size() && same < 0; ++j) {
        if (cv::norm(all.keypoints[j].pt - strong.keypoints[i].pt) < 1e-4f &&
            all.keypoints[j].size == strong.keypoints[i].size &&
            all.keypoints[j].angle == strong.keypoints[i].angle)
          same = static_cast<int>(j);
      }
      REQUIRE(same >= 0);
      CHECK(cv::norm(strong.descriptors.row(static_cast<int>(i)), all.descriptors.row(same)) ==
            0.0);
    }
  }
  CHECK(checked >= 5);
  CHECK(with_weak >= 3);
}

TEST_CASE("matcher keeps consistent matches and rejects epipolar outliers", "[pipeline]") {
  const StereoCalibration calib = simple_rig();
  MatchingOptions mo;
  mo.min_label_matches = 5;
  LabelQuad lq, rq;
  lq.corners_px = {cv::Point2d(600, 400), {700, 400}, {700, 460}, {600, 460}};
  lq.centroid_px = {650, 430};
  rq = lq;
  for (auto& p : rq.corners_px) p.x -= 33;  // 1500 mm away: disparity 33 px
  rq.centroid_px.x -= 33;
  LabelFeatures lf, rf;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  const int n = 30;
  lf.descriptors.create(n, 128, CV_32F);
  rf.descriptors.create(n, 128, CV_32F);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 128; ++k) {
      lf.descriptors.at<float>(i, k) = u(rng);
      rf.descriptors.at<float>(i, k) = lf.descriptors.at<float>(i, k);
    }
    const cv::Point2f pl(605.0f + 3.0f * i, 405.0f + 1.7f * i);
    // Every third match is displaced 5 px off its epipolar line (the image row here).
    const cv::Point2f pr = pl + cv::Point2f(-33, i % 3 == 0 ? 5.0f : 0.0f);
    lf.keypoints.emplace_back(pl, 4.0f, 30.0f, 0.1f, 1);
    rf.keypoints.emplace_back(pr, 4.0f, 32.0f, 0.1f, 1);
  }
  undistort_features(lf, calib.M1, calib.D1);
  undistort_features(rf, calib.M2, calib.D2);
  const StereoMatches m = match_labels({lq}, {lf}, {rq}, {rf}, calib, mo, false, 1);
  REQUIRE(m.pairs.size() == 1);
  CHECK(m.pairs[0].matches.size() == 20);
  CHECK(m.epipolar_rejected == 10);
  for (const auto& fm : m.pairs[0].matches) CHECK(fm.epipolar_px < mo.epipolar_threshold_px);
}

TEST_CASE("tracking pairs each label with its own right outline, its matches on the true plane",
          "[pipeline]") {
  // Four labels at the paper's geometry, flat to 45 degrees tilted, their outlines the truth's
  // corners; the right outlines in reverse order, so that pairing by index would be wrong.
  const std::vector<testing::LabelSpec> specs = {
      {{-250, -150, 1400}, {0, 0, -1}, 10, 110, 70},
      {{200, -120, 1500}, {0.5, 0.2, -1}, 60, 100, 60},
      {{-180, 170, 1600}, {-0.7, 0.6, -1}, 130, 140, 90},
      {{230, 180, 1350}, {0.3, -1.0, -1}, 80, 90, 55},
  };
  testing::SceneOptions so;
  so.allow_border_labels = false;
  const testing::Scene scene = testing::render_scene(testing::RigGeometry::paper(), so, specs, 21);
  REQUIRE(scene.labels.size() == specs.size());
  auto quad = [](const std::array<cv::Point2d, 4>& c) {
    LabelQuad q;
    q.corners_px = c;
    q.centroid_px = 0.25 * (c[0] + c[1] + c[2] + c[3]);
    return q;
  };
  std::vector<LabelQuad> lq, rq;
  for (const auto& t : scene.labels) lq.push_back(quad(t.pose.corners_left_px));
  for (auto t = scene.labels.rbegin(); t != scene.labels.rend(); ++t)
    rq.push_back(quad(t->pose.corners_right_px));
  const MatchingOptions mo;
  const StereoMatches m = track_labels(scene.left, scene.right, lq, rq, scene.calib, mo, 2);
  REQUIRE(m.pairs.size() == specs.size());
  const double f = scene.calib.M2(0, 0);
  for (const auto& p : m.pairs) {
    const int n = static_cast<int>(specs.size());
    CHECK(p.right == n - 1 - p.left);
    CHECK(static_cast<int>(p.matches.size()) >= 20);
    // Where the left point's ray meets the label's true plane, seen from the right camera.
    const testing::TruthLabel& t = scene.labels[p.left];
    std::vector<double> err;
    for (const auto& fm : p.matches) {
      const cv::Vec3d ray(fm.left.x, fm.left.y, 1);
      const double s = t.pose.z_axis.dot(t.pose.centroid_mm) / t.pose.z_axis.dot(ray);
      const cv::Vec3d X = scene.calib.R * (s * ray) + scene.calib.T;
      err.push_back(f * cv::norm(cv::Point2d(X[0] / X[2], X[1] / X[2]) - fm.right));
    }
    std::sort(err.begin(), err.end());
    INFO("label " << p.left << ": " << err.size() << " matches, median " << err[err.size() / 2]
                  << " px, largest " << err.back() << " px");
    // Measured: median 0.07-0.10 px, largest 0.19-0.29 px; without the right crop's grey mapped
    // onto the left's, median 0.18-0.24 px and largest 0.59-0.82 px.
    CHECK(err[err.size() / 2] < 0.15);
    CHECK(err.back() < 0.5);
  }
}

TEST_CASE("matcher enforces the rotation constraint", "[pipeline]") {
  const StereoCalibration calib = simple_rig();
  MatchingOptions mo;
  mo.min_label_matches = 3;
  LabelQuad q;
  q.corners_px = {cv::Point2d(600, 400), {700, 400}, {700, 460}, {600, 460}};
  q.centroid_px = {650, 430};
  LabelFeatures lf, rf;
  lf.descriptors = cv::Mat::eye(8, 128, CV_32F);
  rf.descriptors = cv::Mat::eye(8, 128, CV_32F);
  for (int i = 0; i < 8; ++i) {
    lf.keypoints.emplace_back(cv::Point2f(610.0f + 10 * i, 420), 4.0f, 10.0f, 0.1f, 1);
    rf.keypoints.emplace_back(cv::Point2f(600.0f + 10 * i, 420), 4.0f, i < 4 ? 15.0f : 60.0f, 0.1f,
                              1);
  }
  undistort_features(lf, calib.M1, calib.D1);
  undistort_features(rf, calib.M2, calib.D2);
  const StereoMatches m = match_labels({q}, {lf}, {q}, {rf}, calib, mo, true, 1);
  REQUIRE(m.pairs.size() == 1);
  CHECK(m.pairs[0].matches.size() == 4);
}

TEST_CASE("robust plane fit recovers a known plane despite outliers", "[pipeline]") {
  const cv::Vec3d n = cv::normalize(cv::Vec3d(0.3, -0.2, -1.0));
  const cv::Vec3d p0(100, -50, 1500);
  const cv::Vec3d u = cv::normalize(n.cross(cv::Vec3d(1, 0, 0))), v = n.cross(u);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 1.0);
  std::uniform_real_distribution<double> pos(-60, 60);
  std::vector<cv::Vec3d> pts;
  for (int i = 0; i < 80; ++i) pts.push_back(p0 + pos(rng) * u + pos(rng) * v + noise(rng) * n);
  for (int i = 0; i < 20; ++i)
    pts.push_back(p0 + pos(rng) * u + pos(rng) * v + (40 + pos(rng)) * n);
  const PlaneFit f = fit_plane_robust(pts, 4.0, 200);
  REQUIRE(f.ok);
  const double angle = std::acos(std::min(1.0, f.plane.normal.dot(n))) * 180 / CV_PI;
  CHECK(angle < 1.5);
  CHECK(std::abs(f.plane.distance(p0)) < 0.6);
  CHECK(f.plane.normal.dot(p0) < 0);  // toward the camera
  CHECK(f.inliers >= 78);
  CHECK(f.inliers <= 85);
}

TEST_CASE("triangulation recovers a point seen by both cameras", "[pipeline]") {
  StereoCalibration c = simple_rig();
  cv::Rodrigues(cv::Vec3d(0.01, -0.02, 0.005), c.R);
  const cv::Vec3d X(120, -80, 1400);
  const cv::Vec3d Xr = c.R * X + c.T;
  cv::Vec3d got;
  REQUIRE(triangulate_midpoint(c, {X[0] / X[2], X[1] / X[2]}, {Xr[0] / Xr[2], Xr[1] / Xr[2]}, got));
  CHECK(cv::norm(got - X) < 1e-6);
}

TEST_CASE("pose: right-handed, X along the long side, Z toward the camera", "[pipeline]") {
  Plane plane;
  plane.normal = cv::normalize(cv::Vec3d(0.2, 0.1, -1));
  const cv::Vec3d c(50, 30, 1200);
  plane.offset_mm = -plane.normal.dot(c);
  // A 120 x 60 rectangle on the plane whose long side runs along image y (rotated 90 deg).
  const cv::Vec3d a = cv::normalize(plane.normal.cross(cv::Vec3d(1, 0, 0)));
  const cv::Vec3d b = plane.normal.cross(a);
  const std::array<cv::Vec3d, 4> P{c - 60 * a - 30 * b, c + 60 * a - 30 * b, c + 60 * a + 30 * b,
                                   c - 60 * a + 30 * b};
  std::array<cv::Point2d, 4> norm{};
  for (int k = 0; k < 4; ++k) norm[k] = {P[k][0] / P[k][2], P[k][1] / P[k][2]};
  LabelPose pose;
  std::array<int, 4> order{};
  REQUIRE(pose_from_plane(plane, norm, pose, order));
  CHECK(cv::norm(pose.centroid_mm - c) < 1e-6);
  CHECK(pose.long_side_mm == Approx(120).epsilon(1e-6));
  CHECK(pose.short_side_mm == Approx(60).epsilon(1e-6));
  CHECK(std::abs(pose.x_axis.dot(a)) == Approx(1).epsilon(1e-9));
  CHECK(cv::norm(pose.x_axis.cross(pose.y_axis) - pose.z_axis) < 1e-9);
  CHECK(pose.z_axis.dot(pose.centroid_mm) < 0);
  CHECK(std::abs(pose.x_axis.dot(pose.y_axis)) < 1e-12);
  // Corner 0 at (-x, -y), corner 2 at (+x, +y).
  CHECK((pose.corners_mm[0] - c).dot(pose.x_axis) < 0);
  CHECK((pose.corners_mm[0] - c).dot(pose.y_axis) < 0);
  CHECK((pose.corners_mm[2] - c).dot(pose.x_axis) > 0);
  CHECK((pose.corners_mm[2] - c).dot(pose.y_axis) > 0);
}

TEST_CASE("best-label strategies order the labels", "[pipeline]") {
  std::vector<LabelPose> labels(3);
  labels[0].centroid_mm = {0, 100, 1500};  // far, low (y down is "down")
  labels[0].matches = 50;
  labels[0].z_axis = cv::normalize(cv::Vec3d(0.5, 0, -1));
  labels[1].centroid_mm = {0, -200, 1200};  // nearest and highest
  labels[1].matches = 10;
  labels[1].z_axis = cv::normalize(cv::Vec3d(0.8, 0, -1));
  labels[2].centroid_mm = {0, 0, 1400};
  labels[2].matches = 30;
  labels[2].z_axis = {0, 0, -1};  // facing the camera
  auto first = [&](BestLabelStrategy s) {
    auto l = labels;
    rank_labels(l, s, {0, -1, 0});
    return l[0].matches;
  };
  CHECK(first(BestLabelStrategy::most_matches) == 50);
  CHECK(first(BestLabelStrategy::nearest) == 10);
  CHECK(first(BestLabelStrategy::highest) == 10);
  CHECK(first(BestLabelStrategy::least_tilt) == 30);
  auto l = labels;
  rank_labels(l, BestLabelStrategy::highest, {0, 1, 0});  // up along +y: label 0 is highest
  CHECK(l[0].matches == 50);
}

TEST_CASE("JSON carries every field of the contract", "[pipeline]") {
  PipelineResult r;
  r.ok = true;
  r.labels.resize(1);
  r.labels[0].centroid_mm = {1, 2, 3};
  r.labels[0].matches = 7;
  r.labels[0].cut_corner = true;
  r.best = 0;
  r.timing.total_ms = 12.5;
  r.recovered_labels = 1;
  r.left_blur_px = 0.75;
  r.right_blur_px = 1.25;
  r.blur_matched = true;
  const auto j = nlohmann::json::parse(to_json(r));
  REQUIRE(j["labels"].size() == 1);
  const auto& l = j["labels"][0];
  for (const char* key :
       {"centroid_mm", "x_axis", "y_axis", "z_axis", "corners_mm", "corners_left_px",
        "corners_right_px", "size_mm", "matches", "plane_rms_mm", "cut_corner"}) {
    CHECK(l.contains(key));
  }
  CHECK(l["centroid_mm"][2] == 3.0);
  CHECK(l["corners_mm"].size() == 4);
  CHECK(l["corners_mm"][0].size() == 3);
  CHECK(l["corners_left_px"][0].size() == 2);
  CHECK(l["matches"] == 7);
  CHECK(l["cut_corner"] == true);
  CHECK(j["best"] == 0);
  CHECK(j["recovered_labels"] == 1);  // of the labels, how many were found in one image only
  CHECK(j["edge_blur_px"]["left"] == 0.75);
  CHECK(j["edge_blur_px"]["right"] == 1.25);
  CHECK(j["edge_blur_px"]["matched"] == true);
  for (const char* key : {"detect", "match", "reconstruct", "total"}) {
    CHECK(j["timing_ms"].contains(key));
  }
  PipelineResult empty;
  empty.ok = true;
  const auto e = nlohmann::json::parse(to_json(empty));
  CHECK(e["best"] == -1);
  CHECK(e["labels"].empty());
}

TEST_CASE("print spread tells a printed label from plain cardboard", "[pipeline]") {
  const auto label = rotated_rect({300, 240}, 140, 90, 17);
  const auto box = rotated_rect({305, 245}, 200, 140, 17);
  const cv::Mat img = draw_scene(label, &box, 1);
  std::array<cv::Point2d, 4> corners{};
  for (int k = 0; k < 4; ++k) corners[k] = label[k];
  const double printed = print_spread(img, corners);
  CHECK(printed >= 0.35);
  // Cardboard: grey 140 with fibre-scale texture of a few grey levels and blotches, as boxes are.
  cv::Mat card(480, 640, CV_32F), blotch(480, 640, CV_32F);
  cv::setRNGSeed(3);
  cv::randn(card, 0, 6);
  cv::GaussianBlur(card, card, {0, 0}, 1.2);
  cv::randn(blotch, 0, 40);
  cv::GaussianBlur(blotch, blotch, {0, 0}, 8);
  cv::Mat card8;
  cv::Mat(card * 2.0 + blotch + 140).convertTo(card8, CV_8U);
  const double plain = print_spread(card8, corners);
  INFO("printed " << printed << ", cardboard " << plain);
  CHECK(plain < PipelineOptions{}.reconstruction.min_print_spread);
  CHECK(plain > 0);
  // Degenerate quads measure nothing.
  CHECK(print_spread(img, {cv::Point2d(10, 10), {12, 10}, {12, 12}, {10, 12}}) == 0);
  CHECK(print_spread(cv::Mat(), corners) == 0);
}

TEST_CASE("options name the offending key", "[pipeline]") {
  PipelineOptions o;
  CHECK(o.validate().ok());
  o.reconstruction.min_print_spread = 1;
  CHECK(o.validate().error().find("pipeline.reconstruction.min_print_spread") != std::string::npos);
  o = {};
  o.matching.max_rotation_deg = 0;
  REQUIRE_FALSE(o.validate().ok());
  CHECK(o.validate().error().find("pipeline.matching.max_rotation_deg") != std::string::npos);
  o = {};
  o.detection.mser_max_area = o.detection.mser_min_area;
  CHECK(o.validate().error().find("pipeline.detection.mser_max_area") != std::string::npos);
  o = {};
  o.up_axis = {0, 0, 0};
  CHECK(o.validate().error().find("pipeline.up_axis") != std::string::npos);
  CHECK(PipelineOptions::paper().validate().ok());
  CHECK(parse_best_label_strategy("least_tilt") == BestLabelStrategy::least_tilt);
  CHECK_FALSE(parse_best_label_strategy("tallest").has_value());
  CHECK(to_string(PipelineMethod::paper) == "paper");
  CHECK(parse_pipeline_method("fast") == PipelineMethod::fast);
}

TEST_CASE("pipeline refuses bad input without throwing", "[pipeline]") {
  auto bad = PipelineOptions{};
  bad.matching.ratio = 2;
  auto refused = Pipeline::create(simple_rig(), bad);
  REQUIRE_FALSE(refused.ok());
  CHECK(refused.error().find("pipeline.matching.ratio") != std::string::npos);

  auto p = Pipeline::create(simple_rig(), PipelineOptions{});
  REQUIRE(p.ok());
  const cv::Mat good(960, 1280, CV_8UC1, cv::Scalar(60));
  PipelineResult r = p->run(cv::Mat(), good);
  CHECK_FALSE(r.ok);
  CHECK(r.message.find("left") != std::string::npos);
  r = p->run(good, cv::Mat(480, 640, CV_8UC1, cv::Scalar(60)));
  CHECK_FALSE(r.ok);
  r = p->run(cv::Mat(480, 640, CV_8UC1, cv::Scalar(60)),
             cv::Mat(480, 640, CV_8UC1, cv::Scalar(60)));
  CHECK_FALSE(r.ok);
  CHECK(r.message.find("calibration") != std::string::npos);
  r = p->run(cv::Mat(960, 1280, CV_32FC1, cv::Scalar(0)), good);
  CHECK_FALSE(r.ok);
  // Colour input and an empty scene: a normal result with zero labels.
  cv::Mat colour;
  cv::cvtColor(good, colour, cv::COLOR_GRAY2BGR);
  r = p->run(colour, good);
  CHECK(r.ok);
  CHECK(r.labels.empty());
  CHECK(r.best == -1);
}
