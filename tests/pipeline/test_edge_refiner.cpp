// SPDX-License-Identifier: Apache-2.0
// Edge line-fit corner refinement against exactly rendered labels with known corners.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <vector>

#include "pipeline/edge_refiner.hpp"
#include "tests/pipeline/refine_test_scene.hpp"

namespace {

double max_corner_error(const std::array<cv::Point2d, 4>& a, const std::array<cv::Point2d, 4>& b) {
  double e = 0;
  for (int i = 0; i < 4; ++i) e = std::max(e, std::hypot(a[i].x - b[i].x, a[i].y - b[i].y));
  return e;
}

double mean_corner_error(const std::array<cv::Point2d, 4>& a, const std::array<cv::Point2d, 4>& b) {
  double e = 0;
  for (int i = 0; i < 4; ++i) e += std::hypot(a[i].x - b[i].x, a[i].y - b[i].y);
  return e / 4;
}

std::array<cv::Point2d, 4> perturbed(const std::array<cv::Point2d, 4>& c, double amplitude_px,
                                     std::uint64_t seed) {
  cv::RNG rng(seed);
  std::array<cv::Point2d, 4> out = c;
  for (auto& p : out) {
    p.x += rng.uniform(-amplitude_px, amplitude_px);
    p.y += rng.uniform(-amplitude_px, amplitude_px);
  }
  return out;
}

// Axis-aligned grey rectangles drawn at 4x on a floor of grey 60, area-averaged to `size`, blurred
// (sigma 0.7 px) and noised (sigma 2). A rectangle (x0, y0, x1, y1) has its edges on pixel
// boundaries: at x0 - 0.5 etc. in pixel-centre coordinates.
struct Rect {
  double x0, y0, x1, y1;
  int grey;
};
cv::Mat draw_rects(cv::Size size, const std::vector<Rect>& rects, std::uint64_t noise_seed) {
  constexpr int kSuper = 4;
  cv::Mat big(size * kSuper, CV_8UC1, cv::Scalar(60));
  for (const Rect& q : rects) {
    // fillConvexPoly includes its last row and column.
    const int l = cvRound(q.x0 * kSuper), t = cvRound(q.y0 * kSuper);
    const int r = cvRound(q.x1 * kSuper) - 1, b = cvRound(q.y1 * kSuper) - 1;
    const cv::Point pts[4] = {{l, t}, {r, t}, {r, b}, {l, b}};
    cv::fillConvexPoly(big, pts, 4, cv::Scalar(q.grey));
  }
  cv::Mat img;
  cv::resize(big, img, size, 0, 0, cv::INTER_AREA);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.7);
  cv::Mat noise(size, CV_16SC1);
  cv::RNG(noise_seed).fill(noise, cv::RNG::NORMAL, 0, 2.0);
  img.convertTo(img, CV_16SC1);
  img += noise;
  img.convertTo(img, CV_8UC1);
  return img;
}

// The label the drawings below hold (the rectangle 100..220 x 100..170 of the drawing grid: its
// edges on pixel boundaries, so its corners at pixel-centre coordinates + 0.5), refined through a
// camera without distortion.
const std::array<cv::Point2d, 4> kDrawnLabel = {cv::Point2d(99.5, 99.5), cv::Point2d(219.5, 99.5),
                                                cv::Point2d(219.5, 169.5),
                                                cv::Point2d(99.5, 169.5)};

labelpose::QuadRefinement refine_drawn(const cv::Mat& img,
                                       const std::array<cv::Point2d, 4>& start) {
  const cv::Matx33d K(1000, 0, 160, 0, 1000, 130, 0, 0, 1);
  return labelpose::refine_quad_edges(img, start, K, cv::Mat::zeros(1, 5, CV_64F),
                                      labelpose::EdgeRefinerOptions{});
}

// The drawn label's outline refined whole (every side at kWeakSideSupport or more) and within
// max_error_px of the drawing at every corner.
void check_whole_outline(const labelpose::QuadRefinement& r, double max_error_px) {
  REQUIRE(r.ok);
  CHECK(max_corner_error(r.corners_px, kDrawnLabel) < max_error_px);
  for (int k = 0; k < 4; ++k) CHECK(r.edge_support[k] >= labelpose::kWeakSideSupport);
}

}  // namespace

// The cardboard and paper texture next to the outline (not the noise) sets the error floor: on
// untextured renderings the same code is within 0.015 px. Hence: mean over all corners <= 0.05,
// every corner <= 0.1.
TEST_CASE("edge refiner recovers rendered corners to 0.05 px at noise sigma 2") {
  double mean_sum = 0;
  int mean_count = 0;
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    refine_test::LabelSceneSpec spec;
    spec.seed = seed;
    spec.noise_sigma = 2.0;
    spec.tilt_deg = 10.0 * static_cast<double>(seed);
    spec.in_plane_deg = 7.0 + 25.0 * static_cast<double>(seed);
    const auto scene = refine_test::render_label_scene(spec);
    const auto start = perturbed(scene.corners_left_px, 1.5, seed + 100);
    REQUIRE(max_corner_error(start, scene.corners_left_px) > 0.3);

    labelpose::EdgeRefinerOptions opt;
    const auto left =
        labelpose::refine_quad_edges(scene.left, start, scene.calib.M1, scene.calib.D1, opt);
    INFO(left.message);
    REQUIRE(left.ok);
    const double err_left = max_corner_error(left.corners_px, scene.corners_left_px);
    const double mean_left = mean_corner_error(left.corners_px, scene.corners_left_px);
    const auto right = labelpose::refine_quad_edges(
        scene.right, perturbed(scene.corners_right_px, 1.5, seed + 200), scene.calib.M2,
        scene.calib.D2, opt);
    REQUIRE(right.ok);
    const double err_right = max_corner_error(right.corners_px, scene.corners_right_px);
    const double mean_right = mean_corner_error(right.corners_px, scene.corners_right_px);
    std::printf(
        "edge refiner seed %d: mean/max corner error left %.4f/%.4f right %.4f/%.4f px, blur %.3f "
        "/ %.3f px, %d "
        "points\n",
        static_cast<int>(seed), mean_left, err_left, mean_right, err_right, left.edge_blur_px,
        right.edge_blur_px, left.edge_points);
    mean_sum += mean_left + mean_right;
    mean_count += 2;
    CHECK(err_left <= 0.1);
    CHECK(err_right <= 0.1);
    CHECK(left.edge_points > 120);
    // The right camera is rendered with more blur, and the estimate must see it.
    CHECK(right.edge_blur_px > left.edge_blur_px);
  }
  CHECK(mean_sum / mean_count <= 0.05);
}

TEST_CASE("edge refiner fails cleanly without an outline") {
  refine_test::LabelSceneSpec spec;
  const auto scene = refine_test::render_label_scene(spec);
  std::array<cv::Point2d, 4> start = scene.corners_left_px;
  // A quadrilateral well inside the cardboard-free flat area far from the label.
  for (auto& p : start) p += cv::Point2d(-400, 300);
  const auto r = labelpose::refine_quad_edges(scene.left, start, scene.calib.M1, scene.calib.D1,
                                              labelpose::EdgeRefinerOptions{});
  CHECK_FALSE(r.ok);
  CHECK_FALSE(r.message.empty());
  CHECK(r.corners_px[0] == start[0]);
}

// A label close to its box's edge: the box edge (weaker: cardboard on a darker floor) runs 6 px
// outside the label's top side. With the start corner at that end 3 px too high, part of the
// first search band holds both edges; the outermost rising edge there is the box's. The side must
// still come out on the label's edge, whole.
TEST_CASE("edge refiner keeps to the label's edge when its box edge is in the band") {
  const cv::Mat img = draw_rects({320, 260},
                                 {{70, 94, 250, 200, 105},    // the box top
                                  {100, 100, 220, 170, 215},  // the label
                                  {110, 150, 210, 165, 40}},  // a printed bar
                                 7);
  // Start corners 4-5 px off at the box edge's end: without the refit on each profile's strongest
  // edge, these three starts end with the top side tilted onto the box edge (a weak side).
  for (const cv::Point2d off : {cv::Point2d(0, -5), cv::Point2d(-3, -5), cv::Point2d(-4, -4)}) {
    std::array<cv::Point2d, 4> start = kDrawnLabel;
    start[0] += off;
    const auto r = refine_drawn(img, start);
    INFO("start corner 0 moved by " << off << ": " << r.message);
    check_whole_outline(r, 0.2);
  }
}

// A label 4 px inside its box's right edge, the box on the darker floor: from a start on the box's
// edge (where the detector's region, label and cardboard strip together, put that side), the
// outermost rising edge in the band is the box's. Bench seed 1, scene 1, label 5 came out so,
// 14 mm too wide. Floor outside, cardboard between two rises: the side is moved onto the label.
TEST_CASE("edge refiner moves a side off its box's edge just outside the label") {
  const cv::Mat img = draw_rects({320, 260},
                                 {{70, 80, 224, 200, 120},    // the box top, 4 px past the label
                                  {100, 100, 220, 170, 215},  // the label
                                  {110, 150, 210, 165, 40}},  // a printed bar
                                 19);
  for (const double out : {3.0, 4.0, 5.0}) {
    std::array<cv::Point2d, 4> start = kDrawnLabel;
    start[1].x += out;
    start[2].x += out;
    const auto r = refine_drawn(img, start);
    INFO("right side started " << out << " px out: " << r.message);
    check_whole_outline(r, 0.3);
  }
}

// The same two rises across every side of a label printed with a light border, 4 px wide, on a
// box whose cardboard surrounds it: outside each side lies cardboard, as outside the others, and
// between the rises the border, not cardboard. Either test keeps every side on the label's edge;
// without both, the outline moves onto the border's inner edge.
TEST_CASE("edge refiner keeps a label's light printed border inside its outline") {
  const cv::Mat img = draw_rects({320, 260},
                                 {{70, 80, 250, 190, 120},    // the box top
                                  {100, 100, 220, 170, 165},  // the label's light border
                                  {104, 104, 216, 166, 215},  // its paper
                                  {110, 150, 210, 160, 40}},  // a printed bar
                                 23);
  const auto r = refine_drawn(img, kDrawnLabel);
  INFO(r.message);
  check_whole_outline(r, 0.3);
}

// Something in front of a label hides a stretch of its outline in one piece: there the profiles
// find no edge at all, and edge_gap says how long that stretch is. Print next to a side moves
// single profiles at most.
TEST_CASE("edge refiner measures the stretch of a side an occluder hides") {
  for (const bool occluded : {false, true}) {
    std::vector<Rect> rects = {{70, 80, 250, 200, 105},    // the box top
                               {100, 100, 220, 170, 215},  // the label
                               {103, 110, 108, 160, 40}};  // print 3 px inside the left side
    // Another box's corner over the label's top right corner: the last 30 px of the top side
    // (0.28 of it) and the first 15 px of the right side hidden.
    if (occluded) rects.push_back({190, 60, 280, 115, 120});
    const cv::Mat img = draw_rects({320, 260}, rects, 11);
    const auto r = refine_drawn(img, kDrawnLabel);
    INFO((occluded ? "occluded: " : "whole: ") << r.message);
    REQUIRE(r.ok);
    std::printf("edge gap %s: %.3f %.3f %.3f %.3f\n", occluded ? "occluded" : "whole",
                r.edge_gap[0], r.edge_gap[1], r.edge_gap[2], r.edge_gap[3]);
    CHECK(r.edge_gap[2] < 0.05);
    CHECK(r.edge_gap[3] < 0.05);
    if (occluded) {
      // The side's profiles start and end 6 % of its length in from the corners.
      CHECK(r.edge_gap[0] == Approx((30.0 - 0.06 * 120) / (0.88 * 120)).margin(0.04));
      CHECK(r.edge_gap[1] == Approx((15.0 - 0.06 * 70) / (0.88 * 70)).margin(0.04));
    } else {
      CHECK(r.edge_gap[0] < 0.05);
      CHECK(r.edge_gap[1] < 0.05);
    }
  }
}

// A dimly lit label with a printed frame line close inside its outline: paper 30 grey levels over
// its box, the frame line 1 px wide and 2 px in, 140 grey levels darker. Across each side the
// paper's rise is well under kOutlinePeakFraction of the rise from the line back onto paper; the
// ink that follows the paper's rise makes it the outline. Without that rule the sides come out on
// the line's inner edge, 3.5 px in, from the starts at 0 and -1 px. The fit stays some 0.4 px
// outside the outline: the line's falling edge cuts the outline's gradient short on the inside.
TEST_CASE("edge refiner keeps to a dim outline with a frame line just inside") {
  const cv::Mat img = draw_rects({320, 260},
                                 {{70, 80, 250, 190, 150},    // the box top
                                  {100, 100, 220, 170, 180},  // the label
                                  {102, 102, 218, 168, 40},   // its frame line
                                  {103, 103, 217, 167, 180}},
                                 13);
  const cv::Point2d centre(159.5, 134.5);
  for (const double grow : {-1.0, 0.0, 1.0}) {
    std::array<cv::Point2d, 4> start = kDrawnLabel;
    for (auto& p : start) p += (p - centre) * (grow / 60.0);  // each side about `grow` px out
    const auto r = refine_drawn(img, start);
    INFO("start grown by " << grow << " px: " << r.message);
    std::printf("dim outline, frame line inside, start %+.0f px: max corner error %.3f px\n", grow,
                max_corner_error(r.corners_px, kDrawnLabel));
    check_whole_outline(r, 1.0);
  }
}

// The outline's blur, measured where print lies within the blur window: a frame line 2-4 px
// inside falls and rises again there. The whole window's integral gave 0.06-0.52 px for these
// against 0.69 px without the line; the outer half of the profile does not reach the line.
TEST_CASE("edge refiner measures the outline's blur past a frame line inside it") {
  auto blur = [](double inset, double width) {
    std::vector<Rect> rects = {{70, 80, 250, 190, 130}, {100, 100, 220, 170, 220}};
    if (width > 0) {
      rects.push_back({100 + inset, 100 + inset, 220 - inset, 170 - inset, 40});
      rects.push_back({100 + inset + width, 100 + inset + width, 220 - inset - width,
                       170 - inset - width, 220});
    }
    const cv::Mat img = draw_rects({320, 260}, rects, 17);
    const auto r = refine_drawn(img, kDrawnLabel);
    INFO("frame line " << width << " px wide, " << inset << " px in: " << r.message);
    REQUIRE(r.ok);
    return r.edge_blur_px;
  };
  const double plain = blur(0, 0);
  // Gaussian 0.7 px and the pixel's footprint (1/sqrt(12) px): about 0.76 px, less the
  // interpolation the profiles are sampled with.
  CHECK(plain > 0.5);
  CHECK(plain < 0.9);
  for (const double inset : {2.0, 2.5, 3.0, 4.0}) {
    const double framed = blur(inset, 1.0);
    std::printf("outline blur %.3f px, with a frame line %.1f px inside %.3f px\n", plain, inset,
                framed);
    CHECK(framed == Approx(plain).epsilon(0.1));
  }
}

TEST_CASE("edge refiner options validate names the key") {
  labelpose::EdgeRefinerOptions opt;
  CHECK(opt.validate().ok());
  opt.search_px = 0;
  REQUIRE_FALSE(opt.validate().ok());
  CHECK(opt.validate().error().find("search_px") != std::string::npos);
  opt = labelpose::EdgeRefinerOptions{};
  opt.support_px = 0;
  REQUIRE_FALSE(opt.validate().ok());
  CHECK(opt.validate().error().find("support_px") != std::string::npos);
}
