// SPDX-License-Identifier: Apache-2.0
// The scene renderer is the yardstick of every accuracy figure, so it is tested against its own
// calibration: edges where the truth says, right image consistent with R, T, visibility flags.
#include <catch2/catch.hpp>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/support/scene_renderer.hpp"
#include "tests/support/scene_score.hpp"

using namespace labelpose;
using namespace labelpose::testing;

namespace {

SceneOptions clean_options() {
  SceneOptions o;
  o.noise_sigma = 0;
  o.blur_sigma_left = 0;
  o.blur_sigma_right = 0;
  return o;
}

double bilinear(const cv::Mat& img, cv::Point2d p) {
  const int x0 = static_cast<int>(std::floor(p.x)), y0 = static_cast<int>(std::floor(p.y));
  const double ax = p.x - x0, ay = p.y - y0;
  auto at = [&](int x, int y) { return static_cast<double>(img.at<std::uint8_t>(y, x)); };
  return (1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x0 + 1, y0)) +
         ay * ((1 - ax) * at(x0, y0 + 1) + ax * at(x0 + 1, y0 + 1));
}

// Signed distance from the truth edge to the rendered edge along `inward` (px), from the area
// under the normalised intensity profile: for a symmetric blur of a step this is exact.
double edge_offset_px(const cv::Mat& img, cv::Point2d on_edge, cv::Point2d inward) {
  constexpr double kHalf = 2.5, kStep = 0.05, kLevel = 1.6;  // clear of any print
  double in = 0, out = 0;
  int n_in = 0, n_out = 0;
  for (double s = kLevel; s <= kHalf; s += kStep) {
    in += bilinear(img, on_edge + s * inward), ++n_in;
    out += bilinear(img, on_edge - s * inward), ++n_out;
  }
  in /= n_in, out /= n_out;
  double area = 0;  // integral of the "inside" fraction over [-kHalf, kHalf]
  for (double s = -kHalf; s < kHalf - 1e-9; s += kStep) {
    const double v = bilinear(img, on_edge + (s + kStep / 2) * inward);
    area += (v - out) / (in - out) * kStep;
  }
  // A step exactly at the truth edge has area kHalf; a step at +d (inward) has kHalf - d.
  return kHalf - area;
}

struct EdgeStats {
  double mean = 0, rms = 0;
};

// Profiles across the middle 70 % of one label side, in one camera.
EdgeStats edge_stats(const Scene& scene, const TruthLabel& t, int side, bool right) {
  const auto& calib = scene.calib;
  const cv::Vec3d a = t.pose.corners_mm[side], b = t.pose.corners_mm[(side + 1) % 4];
  const cv::Vec3d c = t.pose.centroid_mm;
  std::vector<cv::Vec3d> pts;
  for (double u = 0.15; u <= 0.85 + 1e-9; u += 0.01) {
    const cv::Vec3d p = a + u * (b - a);
    pts.push_back(p);
    pts.push_back(p + 0.02 * (c - p) / cv::norm(c - p));  // a point just inside: the inward side
  }
  std::vector<cv::Point2d> px;
  cv::Vec3d rvec(0, 0, 0), tvec(0, 0, 0);
  if (right) {
    cv::Rodrigues(cv::Mat(calib.R), rvec);
    tvec = calib.T;
  }
  cv::projectPoints(pts, rvec, tvec, right ? calib.M2 : calib.M1, right ? calib.D2 : calib.D1, px);
  const cv::Mat& img = right ? scene.right : scene.left;
  EdgeStats st;
  int n = 0;
  for (size_t i = 0; i + 1 < px.size(); i += 2) {
    cv::Point2d inward = px[i + 1] - px[i];
    inward /= std::hypot(inward.x, inward.y);
    // The 3D inward direction projects off the image normal of the edge; use the true normal.
    cv::Point2d along = (i + 2 < px.size() ? px[i + 2] : px[i]) - (i >= 2 ? px[i - 2] : px[i]);
    along /= std::hypot(along.x, along.y);
    cv::Point2d normal(-along.y, along.x);
    if (normal.dot(inward) < 0) normal = -normal;
    const double d = edge_offset_px(img, px[i], normal);
    st.mean += d, st.rms += d * d, ++n;
  }
  st.mean /= n;
  st.rms = std::sqrt(st.rms / n);
  return st;
}

cv::Point2d project_right(const StereoCalibration& calib, const cv::Vec3d& p) {
  cv::Vec3d rvec;
  cv::Rodrigues(cv::Mat(calib.R), rvec);
  std::vector<cv::Point2d> out;
  cv::projectPoints(std::vector<cv::Vec3d>{p}, rvec, calib.T, calib.M2, calib.D2, out);
  return out[0];
}

}  // namespace

TEST_CASE("renderer: calibration of the rigs is valid and matches the geometry") {
  for (const auto& rig : {RigGeometry::paper(), RigGeometry::close()}) {
    const StereoCalibration calib = rig.calibration();
    REQUIRE(validate(calib).ok());
    CHECK(calib.baseline_mm() == Approx(rig.baseline_mm).epsilon(1e-9));
    CHECK(calib.right_centre_in_left()[0] == Approx(rig.baseline_mm).epsilon(1e-3));
    CHECK(calib.image_width == 1280);
    CHECK(calib.image_height == 960);
  }
  CHECK(RigGeometry::close().baseline_mm == 100);
  CHECK(RigGeometry::close().distance_max_mm == 1000);
}

TEST_CASE("renderer: rendered label edges lie on the projected truth edges (0.05 px)") {
  // One label near the image centre, one off-centre where the distortion moves pixels ~6 px.
  const RigGeometry rig = RigGeometry::close();
  const std::vector<LabelSpec> specs{
      {{40, 20, 600}, {0.15, -0.1, -1}, 17, 120, 80, -1},
      {{-150, -140, 500}, {-0.2, 0.25, -1}, -28, 100, 70, -1},
  };
  const Scene scene = render_scene(rig, clean_options(), specs, 7);
  REQUIRE(scene.labels.size() == 2);
  for (const auto& t : scene.labels) {
    REQUIRE(t.fully_visible);
    for (int side = 0; side < 4; ++side)
      for (bool right : {false, true}) {
        const EdgeStats st = edge_stats(scene, t, side, right);
        INFO("label at " << t.pose.centroid_mm << " side " << side << (right ? " right" : " left"));
        CHECK(std::abs(st.mean) < 0.05);
        CHECK(st.rms < 0.15);
      }
  }
}

TEST_CASE("renderer: edge check is sensitive (a wrong calibration is caught)") {
  // The same scene scored against a calibration whose left principal point is off by 0.3 px must
  // fail the 0.05 px edge bound: the test above could not pass with a mis-rendered image.
  const RigGeometry rig = RigGeometry::close();
  Scene scene =
      render_scene(rig, clean_options(), {{{40, 20, 600}, {0.15, -0.1, -1}, 17, 120, 80}}, 7);
  REQUIRE(scene.labels.size() == 1);
  scene.calib.M1(0, 2) += 0.3;
  double worst = 0;
  for (int side = 0; side < 4; ++side)
    worst = std::max(worst, std::abs(edge_stats(scene, scene.labels[0], side, false).mean));
  CHECK(worst > 0.2);
}

TEST_CASE("renderer: a textured label point found in the right image obeys the calibration") {
  const RigGeometry rig = RigGeometry::paper();
  const Scene scene =
      render_scene(rig, clean_options(), {{{60, -30, 1400}, {0.1, 0.05, -1}, 8, 140, 90}}, 11);
  REQUIRE(scene.labels.size() == 1);
  const TruthLabel& t = scene.labels[0];
  const cv::Matx33d F = scene.calib.fundamental();
  int checked = 0;
  // Points on the printed area: inside the label, away from its border.
  for (double fu : {-0.25, 0.0, 0.25})
    for (double fv : {-0.2, 0.2}) {
      const cv::Vec3d p = t.pose.centroid_mm + fu * t.pose.long_side_mm * t.pose.x_axis +
                          fv * t.pose.short_side_mm * t.pose.y_axis;
      std::vector<cv::Point2d> pl;
      cv::projectPoints(std::vector<cv::Vec3d>{p}, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0),
                        scene.calib.M1, scene.calib.D1, pl);
      const cv::Point2d pr = project_right(scene.calib, p);
      constexpr int kHalf = 7, kSearch = 6;
      const cv::Rect tpl_rect(static_cast<int>(std::lround(pl[0].x)) - kHalf,
                              static_cast<int>(std::lround(pl[0].y)) - kHalf, 2 * kHalf + 1,
                              2 * kHalf + 1);
      const cv::Mat tpl = scene.left(tpl_rect);
      cv::Scalar mean, sd;
      cv::meanStdDev(tpl, mean, sd);
      if (sd[0] < 10) continue;  // blank paper: nothing to match
      const cv::Point2d tpl_centre_offset =
          pl[0] - cv::Point2d(tpl_rect.x + kHalf, tpl_rect.y + kHalf);
      const cv::Point2d guess = pr - tpl_centre_offset;
      const cv::Rect search(static_cast<int>(std::lround(guess.x)) - kHalf - kSearch,
                            static_cast<int>(std::lround(guess.y)) - kHalf - kSearch,
                            2 * (kHalf + kSearch) + 1, 2 * (kHalf + kSearch) + 1);
      cv::Mat score;
      cv::matchTemplate(scene.right(search), tpl, score, cv::TM_CCOEFF_NORMED);
      cv::Point best;
      double best_score;
      cv::minMaxLoc(score, nullptr, &best_score, nullptr, &best);
      REQUIRE(best.x > 0);
      REQUIRE(best.y > 0);
      REQUIRE(best.x < score.cols - 1);
      REQUIRE(best.y < score.rows - 1);
      auto parabola = [](float a, float b, float c) { return 0.5 * (a - c) / (a - 2 * b + c); };
      const double dx =
          parabola(score.at<float>(best.y, best.x - 1), score.at<float>(best.y, best.x),
                   score.at<float>(best.y, best.x + 1));
      const double dy =
          parabola(score.at<float>(best.y - 1, best.x), score.at<float>(best.y, best.x),
                   score.at<float>(best.y + 1, best.x));
      const cv::Point2d found(search.x + best.x + dx + kHalf + tpl_centre_offset.x,
                              search.y + best.y + dy + kHalf + tpl_centre_offset.y);
      CHECK(best_score > 0.8);  // perspective and blur differ between the views
      // Where the calibration says the point is, to template-matching precision.
      CHECK(std::hypot(found.x - pr.x, found.y - pr.y) < 0.3);
      // And on the epipolar line of its left pixel (undistorted coordinates).
      std::vector<cv::Point2d> ul, ur;
      cv::undistortPoints(std::vector<cv::Point2d>{pl[0]}, ul, scene.calib.M1, scene.calib.D1,
                          cv::noArray(), scene.calib.M1);
      cv::undistortPoints(std::vector<cv::Point2d>{found}, ur, scene.calib.M2, scene.calib.D2,
                          cv::noArray(), scene.calib.M2);
      const cv::Vec3d line = F * cv::Vec3d(ul[0].x, ul[0].y, 1);
      const double dist =
          std::abs(line.dot(cv::Vec3d(ur[0].x, ur[0].y, 1))) / std::hypot(line[0], line[1]);
      CHECK(dist < 0.3);
      ++checked;
    }
  CHECK(checked >= 3);
}

TEST_CASE("renderer: fully_visible is false for border-cut and occluded labels") {
  const RigGeometry rig = RigGeometry::paper();
  const double z = 1500;
  const std::vector<LabelSpec> specs{
      {{0, 0, z}, {0, 0, -1}, 0, 100, 60, -1},           // 0: clear
      {{-960, 100, z}, {0, 0, -1}, 0, 100, 60, -1},      // 1: crosses the left image border
      {{300, 250, z}, {0, 0, -1}, 0, 120, 80, -1},       // 2: partly under label 3's box
      {{330, 270, z - 150}, {0, 0, -1}, 0, 60, 40, -1},  // 3: closer, on top
      {{-300, -250, z}, {0.3, 0, -1}, 30, 100, 60, 2},   // 4: clear, cut corner
  };
  const Scene scene = render_scene(rig, SceneOptions{}, specs, 3);
  REQUIRE(scene.labels.size() == specs.size());
  CHECK(scene.labels[0].fully_visible);
  CHECK_FALSE(scene.labels[1].fully_visible);
  CHECK_FALSE(scene.labels[2].fully_visible);
  CHECK(scene.labels[3].fully_visible);
  CHECK(scene.labels[4].fully_visible);
  // Hidden pixels are counted: none of a clear label or of one the border cuts; of label 2, a
  // good part in each image (label 3's box is a 6th of its size).
  for (int i : {0, 1, 3, 4}) {
    CHECK(scene.labels[i].occluded_px_left == 0);
    CHECK(scene.labels[i].occluded_px_right == 0);
  }
  CHECK_FALSE(scene.labels[1].inside_images);
  for (int i : {0, 2, 3, 4}) CHECK(scene.labels[i].inside_images);
  CHECK(scene.labels[2].occluded_px_left > 50);
  CHECK(scene.labels[2].occluded_px_right > 50);
  CHECK(scene.labels[4].pose.cut_corner);
  CHECK(scene.labels[4].cut_corner_index == 2);
  CHECK(scene.labels[4].cut_leg_mm >= 0.15 * 60 - 1e-9);
  CHECK(scene.labels[4].cut_leg_mm <= 0.30 * 60 + 1e-9);
  // The cut corner shows cardboard, the opposite corner shows paper.
  auto inset_px = [&](const TruthLabel& t, int corner) {
    const cv::Point2d c = t.pose.corners_left_px[corner];
    const cv::Point2d o = t.pose.corners_left_px[(corner + 2) % 4];
    const cv::Point2d p = c + 0.04 * (o - c);
    return static_cast<double>(scene.left.at<std::uint8_t>(static_cast<int>(std::lround(p.y)),
                                                           static_cast<int>(std::lround(p.x))));
  };
  CHECK(inset_px(scene.labels[4], 2) + 40 < inset_px(scene.labels[4], 0));
  // Truth frame is right-handed, unit, normal toward the camera.
  for (const auto& t : scene.labels) {
    CHECK(cv::norm(t.pose.x_axis.cross(t.pose.y_axis) - t.pose.z_axis) < 1e-12);
    CHECK(t.pose.z_axis.dot(t.pose.centroid_mm) < 0);
    CHECK(cv::norm(t.pose.corners_mm[1] - t.pose.corners_mm[0]) == Approx(t.pose.long_side_mm));
  }
}

TEST_CASE("renderer: random scenes are deterministic and follow the options") {
  const RigGeometry rig = RigGeometry::paper();
  const SceneOptions options;
  const Scene a = render_scene(rig, options, 42);
  const Scene b = render_scene(rig, options, 42);
  const Scene c = render_scene(rig, options, 43);
  REQUIRE(!a.left.empty());
  CHECK(cv::norm(a.left, b.left, cv::NORM_INF) == 0);
  CHECK(cv::norm(a.right, b.right, cv::NORM_INF) == 0);
  CHECK(cv::norm(a.left, c.left, cv::NORM_L1) > 0);
  REQUIRE(a.labels.size() == b.labels.size());
  for (const Scene* s : {&a, &c}) {
    const int n = static_cast<int>(s->labels.size());
    CHECK(n >= options.min_labels);
    CHECK(n <= options.max_labels);
    int cut = 0, visible = 0;
    for (const auto& t : s->labels) {
      cut += t.pose.cut_corner ? 1 : 0;
      visible += t.fully_visible ? 1 : 0;
      CHECK(t.pose.long_side_mm >= options.min_label_mm);
      CHECK(t.pose.long_side_mm <= options.max_label_mm);
      const double tilt = std::acos(-t.pose.z_axis[2]) * 180 / CV_PI;
      CHECK(tilt <= options.max_tilt_deg + 1e-9);
      const double z = t.pose.centroid_mm[2];
      CHECK(z >= rig.distance_min_mm);
      CHECK(z <= rig.distance_max_mm);
    }
    CHECK(cut == static_cast<int>(std::lround(options.cut_corner_fraction * n)));
    CHECK(visible >= n / 2);
    CHECK(visible < n);  // border labels and occluders exist by default
  }
  // Noise is independent between cameras and seeds: the difference of two noisy renders of the
  // same layout has the std of two independent sigma-2.5 noises (blur changes nothing there).
  SceneOptions noisy = options;
  const Scene n1 = render_scene(rig, noisy, {{{0, 0, 1500}, {0, 0, -1}, 0, 100, 60}}, 5);
  noisy.noise_sigma = 0;
  const Scene n0 = render_scene(rig, noisy, {{{0, 0, 1500}, {0, 0, -1}, 0, 100, 60}}, 5);
  cv::Mat diff;
  cv::subtract(n1.left, n0.left, diff, cv::noArray(), CV_32F);
  cv::Scalar mean, sd;
  cv::meanStdDev(diff, mean, sd);
  CHECK(sd[0] == Approx(2.5).epsilon(0.05));
  CHECK(std::abs(mean[0]) < 0.05);
}

TEST_CASE("renderer: invalid options give an empty scene") {
  SceneOptions o;
  o.max_labels = 1;
  o.min_labels = 3;
  CHECK(render_scene(RigGeometry::paper(), o, 1).left.empty());
  CHECK_FALSE(o.validate().ok());
  RigGeometry r;
  r.baseline_mm = 0;
  CHECK_FALSE(r.validate().ok());
}

TEST_CASE("scene score: truth scores perfectly, misses and occluded detections are counted") {
  const RigGeometry rig = RigGeometry::paper();
  const Scene scene = render_scene(rig, SceneOptions{}, 42);
  PipelineResult perfect;
  perfect.ok = true;
  for (const auto& t : scene.labels)
    if (t.fully_visible) perfect.labels.push_back(t.pose);
  perfect.best = 0;
  SceneScore s = score_scene(scene, perfect);
  CHECK(s.true_positives == s.truth_visible);
  CHECK(s.false_positives == 0);
  CHECK(s.best_valid);
  for (const auto& e : s.errors) {
    CHECK(e.centroid_mm < 1e-9);
    CHECK(e.normal_deg < 1e-6);
    CHECK(e.in_plane_deg < 1e-6);
    CHECK(e.size_error < 1e-9);
  }

  // Shift one detection by 2 mm, flip another's long axis (no error: axis sign is free), add an
  // occluded label, and report one detection twice.
  PipelineResult r = perfect;
  r.labels[0].centroid_mm += cv::Vec3d(2, 0, 0);
  r.labels[1].x_axis = -r.labels[1].x_axis;
  r.labels[1].long_side_mm *= 1.5;  // the outline of its box, say: still matched by centroid
  r.labels.push_back(r.labels[2]);
  for (const auto& t : scene.labels)
    if (!t.fully_visible) {
      r.labels.push_back(t.pose);
      break;
    }
  s = score_scene(scene, r);
  CHECK(s.true_positives == s.truth_visible);
  CHECK(s.false_positives == 2);
  CHECK(s.errors[0].centroid_mm == Approx(2.0));
  CHECK(s.errors[1].in_plane_deg < 1e-6);
  CHECK(s.errors[1].size_error == Approx(0.5));
  CHECK(s.errors[0].size_error < 1e-9);

  // A label of which a few pixels are hidden is not fully visible: its detection is a false
  // positive, counted also as one no image tells from a visible label, until more is hidden.
  {
    Scene hidden = scene;
    TruthLabel& t = hidden.labels[s.errors[0].truth_index];
    t.fully_visible = false;
    t.occluded_px_left = 3;
    PipelineResult just_that;
    just_that.labels.push_back(t.pose);
    SceneScore h = score_scene(hidden, just_that);
    CHECK(h.false_positives == 1);
    CHECK(h.false_positives_nearly_visible == 1);
    t.occluded_px_right = 500;
    h = score_scene(hidden, just_that);
    CHECK(h.false_positives == 1);
    CHECK(h.false_positives_nearly_visible == 0);
  }
  CHECK(s.false_positives_nearly_visible == 0);  // the occluded label above is well hidden

  // A detection rotated 10 degrees in plane and tilted 5 degrees.
  PipelineResult one;
  one.ok = true;
  LabelPose p = perfect.labels[0];
  const cv::Matx33d in_plane = [&] {
    cv::Mat m;
    cv::Rodrigues(cv::Vec3d(p.z_axis * (10 * CV_PI / 180)), m);
    return cv::Matx33d(m);
  }();
  p.x_axis = in_plane * p.x_axis;
  cv::Mat tilt;
  cv::Rodrigues(cv::Vec3d(p.x_axis * (5 * CV_PI / 180)), tilt);
  p.z_axis = cv::Matx33d(tilt) * p.z_axis;
  one.labels.push_back(p);
  one.best = 0;
  s = score_scene(scene, one);
  REQUIRE(s.errors.size() == 1);
  CHECK(s.errors[0].in_plane_deg == Approx(10).margin(1e-6));
  CHECK(s.errors[0].normal_deg == Approx(5).margin(1e-6));
  CHECK(s.truth_visible - s.true_positives == s.truth_visible - 1);
}
