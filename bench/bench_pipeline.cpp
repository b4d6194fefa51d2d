// SPDX-License-Identifier: Apache-2.0
// Accuracy and speed of the pipeline on a fixed, seeded set of rendered scenes, beside the
// Cramér–Rao bound of the same scenes; the figures of docs/performance.md.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <numeric>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "config/pipeline_file.hpp"
#include "pipeline/label_detector.hpp"
#include "pipeline/pipeline.hpp"
#include "tests/support/scene_renderer.hpp"
#include "tests/support/scene_score.hpp"

using namespace labelpose;
using namespace labelpose::testing;

namespace {

struct Args {
  int scenes = 20;
  std::uint64_t seed = 1;
  std::vector<std::string> geometries{"paper", "close"};
  std::vector<std::string> methods{"fast", "paper"};
  bool repeatability = false;
  bool explain = false;  // print every miss and false positive of the first method
  std::string config;    // pipeline YAML applied on top of the fast method's defaults
  int crb_scenes = 5;
  // Radial distortion of both cameras (RigGeometry::k1, k2); NAN keeps the geometry's own.
  double k1 = NAN, k2 = NAN;
  // The cameras' optical blur (SceneOptions::blur_sigma_left, _right); NAN keeps the bench's own.
  double blur_left = NAN, blur_right = NAN;
};

void usage() {
  std::fprintf(
      stderr,
      "usage: bench_pipeline [--scenes N] [--seed S] [--geometry paper|close|both]\n"
      "                      [--method fast|paper|both] [--repeatability] [--crb-scenes N]\n"
      "                      [--explain] [--config PIPELINE.yaml] [--k1 K1] [--k2 K2]\n"
      "                      [--blur-left PX] [--blur-right PX]\n"
      "  --k1, --k2: the rigs' radial distortion (default -0.08, 0.02; a wide lens: -0.28, "
      "0.11)\n"
      "  --blur-left, --blur-right: each camera's blur, Gaussian sigma in px (default 0.6, 0.8)\n");
}

// `v` as a finite number, the whole of it; false otherwise.
bool parse_finite(const char* v, double& d) {
  char* end = nullptr;
  d = std::strtod(v, &end);
  return end != v && *end == '\0' && std::isfinite(d);
}

bool parse(int argc, char** argv, Args& a) {
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    if (k == "--scenes" || k == "--seed" || k == "--geometry" || k == "--method" ||
        k == "--crb-scenes" || k == "--config" || k == "--k1" || k == "--k2" ||
        k == "--blur-left" || k == "--blur-right") {
      const char* v = value();
      if (!v) return false;
      const std::string s = v;
      if (k == "--scenes") a.scenes = std::max(1, std::atoi(v));
      if (k == "--crb-scenes") a.crb_scenes = std::max(0, std::atoi(v));
      if (k == "--config") a.config = s;
      double d = 0;
      if (k == "--k1" || k == "--k2") {
        if (!parse_finite(v, d)) return false;
        (k == "--k1" ? a.k1 : a.k2) = d;
      }
      if (k == "--blur-left" || k == "--blur-right") {
        if (!parse_finite(v, d) || d < 0 || d > 5) return false;
        (k == "--blur-left" ? a.blur_left : a.blur_right) = d;
      }
      if (k == "--seed") a.seed = std::strtoull(v, nullptr, 10);
      if (k == "--geometry") {
        if (s == "both")
          a.geometries = {"paper", "close"};
        else if (s == "paper" || s == "close")
          a.geometries = {s};
        else
          return false;
      }
      if (k == "--method") {
        if (s == "both")
          a.methods = {"fast", "paper"};
        else if (s == "fast" || s == "paper")
          a.methods = {s};
        else
          return false;
      }
    } else if (k == "--repeatability") {
      a.repeatability = true;
    } else if (k == "--explain") {
      a.explain = true;
    } else {
      return false;
    }
  }
  return true;
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(std::ceil(p * v.size())) - 1)];
}
double mean(const std::vector<double>& v) {
  return v.empty() ? NAN : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
}
double rms(const std::vector<double>& v) {
  if (v.empty()) return NAN;
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / v.size());
}

RigGeometry rig_named(const std::string& name) {
  return name == "close" ? RigGeometry::close() : RigGeometry::paper();
}

// ---- Cramér–Rao bound from the noise-free rendered images ----------------------------------
// Per fully visible label, from the image gradients inside its outline (dilated to include the
// edges) and the rendered noise sigma; see docs/performance.md for the derivation.
struct LabelBound {
  double area_px = 0;
  double disparity_px = 0;  // sigma of the disparity at the label centroid
  double centroid_mm = 0;   // sigma of the centroid along the viewing ray
  double distance_mm = 0;   // sigma of |C| (the paper's measure), same as above to first order
  double normal_deg = 0;    // rms angle of the normal
  double in_plane_deg = 0;  // sigma of the in-plane rotation
};

std::vector<LabelBound> label_bounds(const Scene& clean, double noise_sigma) {
  std::vector<LabelBound> out;
  const double sigma2 = noise_sigma * noise_sigma;
  const double f = clean.calib.M1(0, 0);
  const double B = clean.calib.baseline_mm();
  std::array<cv::Mat, 2> gx, gy;
  for (int cam = 0; cam < 2; ++cam) {
    cv::Mat img;
    (cam ? clean.right : clean.left).convertTo(img, CV_64F);
    // Central differences: the derivative of the mean image (noise-free) at each pixel.
    cv::Sobel(img, gx[cam], CV_64F, 1, 0, 1, 0.5);
    cv::Sobel(img, gy[cam], CV_64F, 0, 1, 1, 0.5);
  }
  for (const auto& t : clean.labels) {
    if (!t.fully_visible) continue;
    const auto& p = t.pose;
    // Disparity plane d(u,v) = a + b (u-uc) + c (v-vc) on the left image; both images noisy,
    // the unknown texture costs a factor 2: Fisher = sum Gx^2 [1 du dv]^T [1 du dv] / (2 sigma^2).
    // Rotation about the normal (with the 2D translation as nuisance) from both images:
    // Fisher = sum [Gx Gy G.(-dv,du)]^T [...] / sigma^2 per image.
    cv::Matx33d fisher_d = cv::Matx33d::zeros();
    cv::Matx33d fisher_r = cv::Matx33d::zeros();
    double area = 0;
    for (int cam = 0; cam < 2; ++cam) {
      const auto& c_px = cam ? p.corners_right_px : p.corners_left_px;
      std::vector<cv::Point> poly;
      for (const auto& q : c_px) poly.emplace_back(cvRound(q.x), cvRound(q.y));
      cv::Mat mask = cv::Mat::zeros(clean.left.size(), CV_8U);
      cv::fillConvexPoly(mask, poly, cv::Scalar(255));
      if (cam == 0) area = cv::countNonZero(mask);
      cv::dilate(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7)));
      cv::Point2d centre(0, 0);
      for (const auto& q : c_px) centre += q * 0.25;
      const cv::Rect box = cv::boundingRect(poly) + cv::Size(8, 8) - cv::Point(4, 4);
      const cv::Rect r = box & cv::Rect(0, 0, mask.cols, mask.rows);
      for (int y = r.y; y < r.y + r.height; ++y)
        for (int x = r.x; x < r.x + r.width; ++x) {
          if (!mask.at<std::uint8_t>(y, x)) continue;
          const double ex = gx[cam].at<double>(y, x), ey = gy[cam].at<double>(y, x);
          const double du = x - centre.x, dv = y - centre.y;
          if (cam == 0) {
            const cv::Vec3d j(ex, ex * du, ex * dv);
            fisher_d += j * j.t() * (1.0 / (2 * sigma2));
          }
          const cv::Vec3d k(ex, ey, -ex * dv + ey * du);
          fisher_r += k * k.t() * (1.0 / sigma2);
        }
    }
    const cv::Matx33d cov_d = fisher_d.inv(cv::DECOMP_SVD);
    const cv::Matx33d cov_r = fisher_r.inv(cv::DECOMP_SVD);
    LabelBound b;
    b.area_px = area;
    b.disparity_px = std::sqrt(cov_d(0, 0));
    const double Z = p.centroid_mm[2];
    const double range = cv::norm(p.centroid_mm);
    // Z = f B / d: sigma_Z = Z^2 / (f B) sigma_d; the centroid moves along the ray by range/Z.
    b.centroid_mm = Z * Z / (f * B) * b.disparity_px * range / Z;
    b.distance_mm = b.centroid_mm;
    // Disparity slopes: d(u,v) = -(f B / h)(n . (u', v', 1)) gives dd/du = -(B/h) n_x,
    // dd/dv = -(B/h) n_y with h the plane's distance from the camera centre.
    const double h = std::abs(p.z_axis.dot(p.centroid_mm));
    const double var_n = (cov_d(1, 1) + cov_d(2, 2)) * (h / B) * (h / B);
    b.normal_deg = std::sqrt(var_n) * 180 / CV_PI;
    b.in_plane_deg = std::sqrt(cov_r(2, 2)) * 180 / CV_PI;
    out.push_back(b);
  }
  return out;
}

// How a fully visible truth label looks from the left camera: the misses are not spread evenly
// over the labels, and recall by kind says which labels a target holds for and which it does not.
struct LabelView {
  double shortest_side_px = 0;  // the shortest of its four sides in the left image
  double tilt_deg = 0;          // its normal against the ray to its centroid
};

LabelView view_of(const TruthLabel& tl) {
  LabelView v;
  const cv::Vec3d ray = -tl.pose.centroid_mm / cv::norm(tl.pose.centroid_mm);
  v.tilt_deg = std::acos(std::clamp(ray.dot(tl.pose.z_axis), -1.0, 1.0)) * 180 / CV_PI;
  const auto& c = tl.pose.corners_left_px;
  v.shortest_side_px = 1e18;
  for (int k = 0; k < 4; ++k)
    v.shortest_side_px = std::min(v.shortest_side_px, cv::norm(c[(k + 1) % 4] - c[k]));
  return v;
}

// The rows of the recall-by-kind table: a label counts in one row of each group (its size in the
// image, its tilt, whether a corner is cut).
struct LabelKind {
  const char* name;
  bool (*holds)(const TruthLabel&, const LabelView&);
};
const std::array<LabelKind, 8> kLabelKinds{{
    {"shortest side in the left image under 25 px",
     [](const TruthLabel&, const LabelView& v) { return v.shortest_side_px < 25; }},
    {"shortest side 25-40 px",
     [](const TruthLabel&, const LabelView& v) {
       return v.shortest_side_px >= 25 && v.shortest_side_px < 40;
     }},
    {"shortest side 40 px or more",
     [](const TruthLabel&, const LabelView& v) { return v.shortest_side_px >= 40; }},
    {"tilted under 45 deg to the viewing ray",
     [](const TruthLabel&, const LabelView& v) { return v.tilt_deg < 45; }},
    {"tilted 45-60 deg",
     [](const TruthLabel&, const LabelView& v) { return v.tilt_deg >= 45 && v.tilt_deg < 60; }},
    {"tilted 60 deg or more",
     [](const TruthLabel&, const LabelView& v) { return v.tilt_deg >= 60; }},
    {"with a cut corner",
     [](const TruthLabel& t, const LabelView&) { return t.cut_corner_index >= 0; }},
    {"without a cut corner",
     [](const TruthLabel& t, const LabelView&) { return t.cut_corner_index < 0; }},
}};

struct MethodStats {
  int truth_visible = 0, tp = 0, fp = 0, scenes_with_truth = 0, best_valid = 0, failed_runs = 0;
  // Per row of kLabelKinds: fully visible truth labels of that kind, and how many were found.
  std::array<int, kLabelKinds.size()> kind_visible{}, kind_found{};
  int fp_nearly_visible = 0;
  int wrong_size = 0;  // true positives of another outline (other_outline())
  std::vector<double> centroid, distance, normal, in_plane;
  std::vector<double> centroid_own;  // of the true positives with their label's own outline
  std::vector<double> t_detect, t_match, t_reconstruct, t_refine, t_total;
  // CPU time of the whole process during run() (all threads): unlike wall time it hardly
  // depends on what else the machine runs, so it compares builds on a shared machine.
  std::vector<double> t_cpu;
  std::vector<double> labels_per_scene;
};

double process_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

std::string fmt(double v, int decimals = 2) {
  if (std::isnan(v)) return "–";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

struct Repeat {
  double centroid_std_mm = NAN, normal_std_deg = NAN, in_plane_std_deg = NAN;
  int labels = 0;
};

// The same close-geometry layout photographed `runs` times with fresh noise, shared by the methods.
std::vector<Scene> repeat_renders(std::uint64_t seed, int runs, SceneOptions options) {
  std::vector<Scene> out;
  for (int r = 0; r < runs; ++r) {
    options.noise_seed = 1000 + static_cast<std::uint64_t>(r);
    out.push_back(render_scene(RigGeometry::close(), options, seed));
  }
  return out;
}

Repeat repeatability(const std::string& method, const std::vector<Scene>& renders) {
  PipelineOptions popt = method == "paper" ? PipelineOptions::paper() : PipelineOptions{};
  auto pipeline = Pipeline::create(renders.front().calib, popt);
  Repeat rep;
  if (!pipeline.ok()) return rep;
  const int runs = static_cast<int>(renders.size());
  std::vector<std::vector<cv::Vec3d>> centroids, normals, xs;
  centroids.resize(renders.front().labels.size());
  normals.resize(renders.front().labels.size());
  xs.resize(renders.front().labels.size());
  for (const Scene& scene : renders) {
    const PipelineResult res = pipeline->run(scene.left, scene.right);
    const SceneScore score = score_scene(scene, res);
    // score.errors does not say which detection matched: match again by centroid.
    for (const auto& e : score.errors) {
      const auto& truth = scene.labels[e.truth_index].pose;
      for (const auto& l : res.labels)
        if (cv::norm(l.centroid_mm - truth.centroid_mm) <= 0.3 * truth.short_side_mm) {
          centroids[e.truth_index].push_back(l.centroid_mm);
          normals[e.truth_index].push_back(l.z_axis);
          cv::Vec3d x = l.x_axis;
          if (x.dot(truth.x_axis) < 0) x = -x;
          xs[e.truth_index].push_back(x);
          break;
        }
    }
  }
  std::vector<double> c_std, n_std, x_std;
  for (size_t i = 0; i < centroids.size(); ++i) {
    if (static_cast<int>(centroids[i].size()) < runs * 3 / 4) continue;  // seldom found
    auto spread = [](const std::vector<cv::Vec3d>& v, bool angular) {
      cv::Vec3d m(0, 0, 0);
      for (const auto& x : v) m += x;
      m /= static_cast<double>(v.size());
      if (angular) m /= cv::norm(m);
      double s = 0;
      for (const auto& x : v) {
        const double d =
            angular ? std::acos(std::clamp(x.dot(m) / cv::norm(x), -1.0, 1.0)) * 180 / CV_PI
                    : cv::norm(x - m);
        s += d * d;
      }
      return std::sqrt(s / (v.size() - 1));
    };
    c_std.push_back(spread(centroids[i], false));
    n_std.push_back(spread(normals[i], true));
    x_std.push_back(spread(xs[i], true));
  }
  rep.labels = static_cast<int>(c_std.size());
  rep.centroid_std_mm = median(c_std);
  rep.normal_std_deg = median(n_std);
  rep.in_plane_std_deg = median(x_std);
  return rep;
}

// Why a truth label was missed or a detection is false: size, tilt, cut corner, and whether
// each image's detector produced a quad at the truth's place (corners within 3 px).
void explain_scene(int index, const Scene& scene, const PipelineResult& res,
                   const PipelineOptions& popt) {
  LabelDetector detector(popt.detection);
  const LabelDetections ld = detector.detect(scene.left);
  const LabelDetections rd = detector.detect(scene.right);
  auto corner_gap = [](const std::array<cv::Point2d, 4>& a, const std::array<cv::Point2d, 4>& b) {
    double best = 1e9;
    // Detected quads run clockwise on screen; truth corners follow the label's axes and may run
    // either way: try every start corner in both directions.
    for (int dir : {1, 3}) {
      for (int s = 0; s < 4; ++s) {
        double worst = 0;
        for (int k = 0; k < 4; ++k) worst = std::max(worst, cv::norm(a[k] - b[(s + dir * k) % 4]));
        best = std::min(best, worst);
      }
    }
    return best;
  };
  auto nearest_quad = [&](const LabelDetections& d, const std::array<cv::Point2d, 4>& truth) {
    double best = 1e9;
    for (const auto& q : d.quads) best = std::min(best, corner_gap(q.corners_px, truth));
    return best;
  };
  for (size_t t = 0; t < scene.labels.size(); ++t) {
    const auto& tl = scene.labels[t];
    bool found = false;
    for (const auto& l : res.labels)
      if (cv::norm(l.centroid_mm - tl.pose.centroid_mm) <= 0.3 * tl.pose.short_side_mm)
        found = true;
    if (found || !tl.fully_visible) continue;
    const double tilt = view_of(tl).tilt_deg;
    const double side_px = cv::norm(tl.pose.corners_left_px[1] - tl.pose.corners_left_px[0]);
    const double side2_px = cv::norm(tl.pose.corners_left_px[3] - tl.pose.corners_left_px[0]);
    cv::Point2d at(0, 0);
    for (const auto& c : tl.pose.corners_left_px) at += 0.25 * c;
    // The pipeline's own account of an outline it dropped there.
    std::string dropped = "no left outline there";
    for (const auto& d : res.dropped) {
      if (cv::norm(d.centroid_left_px - at) <= 0.3 * std::min(side_px, side2_px)) {
        dropped = "dropped: " + d.reason;
        break;
      }
    }
    std::printf(
        "scene %d MISS truth %zu: %.0fx%.0f mm, %.0fx%.0f px, tilt %.0f deg, cut %d, "
        "quad gap L %.1f px R %.1f px, at L(%.0f,%.0f); %s\n",
        index, t, tl.pose.long_side_mm, tl.pose.short_side_mm, side_px, side2_px, tilt,
        tl.cut_corner_index, nearest_quad(ld, tl.pose.corners_left_px),
        nearest_quad(rd, tl.pose.corners_right_px), at.x, at.y, dropped.c_str());
  }
  for (size_t d = 0; d < res.labels.size(); ++d) {
    const auto& l = res.labels[d];
    int best = -1;
    double best_dist = 1e18;
    for (size_t t = 0; t < scene.labels.size(); ++t) {
      const double dist = cv::norm(l.centroid_mm - scene.labels[t].pose.centroid_mm);
      if (dist < best_dist) best = static_cast<int>(t), best_dist = dist;
    }
    const auto& tl = scene.labels[best];
    const bool tp = best_dist <= 0.3 * tl.pose.short_side_mm && tl.fully_visible;
    if (tp && best_dist < 3) continue;
    std::printf(
        "scene %d %s det %zu: nearest truth %d at %.1f mm (visible %d, hidden L %d R %d of %.0f "
        "px, cut %d), size %.0fx%.0f vs %.0fx%.0f mm, matches %d, cut %d, corner gap L %.1f px; "
        "truth's quad gap L %.1f px R %.1f px\n",
        index, tp ? "LARGE-ERROR" : "FALSE", d, best, best_dist, tl.fully_visible ? 1 : 0,
        tl.occluded_px_left, tl.occluded_px_right, quad_area(tl.pose.corners_left_px),
        tl.cut_corner_index, l.long_side_mm, l.short_side_mm, tl.pose.long_side_mm,
        tl.pose.short_side_mm, l.matches, l.cut_corner ? 1 : 0,
        corner_gap(l.corners_left_px, tl.pose.corners_left_px),
        nearest_quad(ld, tl.pose.corners_left_px), nearest_quad(rd, tl.pose.corners_right_px));
  }
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (!parse(argc, argv, args)) {
    usage();
    return 2;
  }
  SceneOptions options;
  if (!std::isnan(args.blur_left)) options.blur_sigma_left = args.blur_left;
  if (!std::isnan(args.blur_right)) options.blur_sigma_right = args.blur_right;
  std::printf("# bench_pipeline: %d scenes per geometry, seed %llu, %d threads\n\n", args.scenes,
              static_cast<unsigned long long>(args.seed), cv::getNumThreads());
  for (const auto& geometry : args.geometries) {
    RigGeometry rig = rig_named(geometry);
    if (!std::isnan(args.k1)) rig.k1 = args.k1;
    if (!std::isnan(args.k2)) rig.k2 = args.k2;
    if (const Status st = rig.validate(); !st) {
      std::fprintf(stderr, "bench_pipeline: %s\n", st.error().c_str());
      return 2;
    }
    // Render first: timing below covers the pipeline only.
    const auto r0 = std::chrono::steady_clock::now();
    std::vector<Scene> scenes;
    for (int i = 0; i < args.scenes; ++i)
      scenes.push_back(render_scene(rig, options, args.seed * 1000 + i));
    const double render_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();

    // Cramér–Rao bound on the first scenes, from their noise-free renders.
    std::vector<LabelBound> bounds;
    SceneOptions clean_opt = options;
    clean_opt.noise_sigma = 0;
    for (int i = 0; i < std::min(args.crb_scenes, args.scenes); ++i) {
      const auto b =
          label_bounds(render_scene(rig, clean_opt, args.seed * 1000 + i), options.noise_sigma);
      bounds.insert(bounds.end(), b.begin(), b.end());
    }
    auto bound_rms = [&](double LabelBound::*m) {
      std::vector<double> v;
      for (const auto& b : bounds) v.push_back(b.*m);
      return rms(v);
    };
    std::vector<double> areas;
    for (const auto& b : bounds) areas.push_back(b.area_px);

    std::vector<MethodStats> stats;
    for (const auto& method : args.methods) {
      MethodStats st;
      PipelineOptions popt = method == "paper" ? PipelineOptions::paper() : PipelineOptions{};
      if (method == "fast" && !args.config.empty()) {
        auto loaded = config::load_pipeline_file(args.config, popt);
        if (!loaded.ok()) {
          std::fprintf(stderr, "bench_pipeline: %s\n", loaded.error().c_str());
          return 2;
        }
        popt = *loaded;
      }
      auto pipeline = Pipeline::create(scenes[0].calib, popt);
      if (!pipeline.ok()) {
        std::fprintf(stderr, "Pipeline::create(%s): %s\n", method.c_str(),
                     pipeline.error().c_str());
        return 1;
      }
      (void)pipeline->run(scenes[0].left, scenes[0].right);  // warm-up: allocations, thread pool
      for (size_t si = 0; si < scenes.size(); ++si) {
        const Scene& scene = scenes[si];
        const double cpu_before = process_cpu_ms();
        const PipelineResult res = pipeline->run(scene.left, scene.right);
        st.t_cpu.push_back(process_cpu_ms() - cpu_before);
        if (args.explain && &method == &args.methods.front())
          explain_scene(static_cast<int>(si), scene, res, popt);
        if (!res.ok) ++st.failed_runs;
        const SceneScore s = score_scene(scene, res);
        st.truth_visible += s.truth_visible;
        st.tp += s.true_positives;
        st.fp += s.false_positives;
        st.fp_nearly_visible += s.false_positives_nearly_visible;
        for (size_t t = 0; t < scene.labels.size(); ++t) {
          const TruthLabel& tl = scene.labels[t];
          if (!tl.fully_visible) continue;
          const bool found = std::any_of(
              s.errors.begin(), s.errors.end(),
              [&](const LabelError& e) { return e.truth_index == static_cast<int>(t); });
          const LabelView v = view_of(tl);
          for (size_t k = 0; k < kLabelKinds.size(); ++k) {
            if (!kLabelKinds[k].holds(tl, v)) continue;
            ++st.kind_visible[k];
            st.kind_found[k] += found ? 1 : 0;
          }
        }
        if (s.truth_visible > 0) {
          ++st.scenes_with_truth;
          st.best_valid += s.best_valid ? 1 : 0;
        }
        for (const auto& e : s.errors) {
          st.centroid.push_back(e.centroid_mm);
          st.distance.push_back(e.distance_mm);
          st.normal.push_back(e.normal_deg);
          st.in_plane.push_back(e.in_plane_deg);
          const bool other = other_outline(e);
          st.wrong_size += other ? 1 : 0;
          if (!other) st.centroid_own.push_back(e.centroid_mm);
        }
        st.t_detect.push_back(res.timing.detect_ms);
        st.t_match.push_back(res.timing.match_ms);
        st.t_reconstruct.push_back(res.timing.reconstruct_ms);
        st.t_refine.push_back(res.timing.refine_ms);
        st.t_total.push_back(res.timing.total_ms);
        st.labels_per_scene.push_back(static_cast<double>(scene.labels.size()));
      }
      stats.push_back(std::move(st));
    }

    std::printf(
        "## Geometry %s: %dx%d, f %.0f px, baseline %.0f mm, labels at %.0f-%.0f mm, k1 %.3g "
        "k2 %.3g\n\n",
        geometry.c_str(), rig.width, rig.height, rig.focal_px, rig.baseline_mm, rig.distance_min_mm,
        rig.distance_max_mm, rig.k1, rig.k2);
    std::printf(
        "%d scenes (rendered in %.1f s), mean %.1f labels per scene, noise sigma %.1f, "
        "blur %.2f / %.2f px; CRB from %zu labels of %d scenes, median label area %.0f px\n\n",
        args.scenes, render_s,
        mean(stats.empty() ? std::vector<double>{} : stats[0].labels_per_scene),
        options.noise_sigma, options.blur_sigma_left, options.blur_sigma_right, bounds.size(),
        std::min(args.crb_scenes, args.scenes), median(areas));
    std::printf("| metric |");
    for (const auto& m : args.methods) std::printf(" %s |", m.c_str());
    std::printf(" CRB (rms σ) |\n|---|");
    for (size_t i = 0; i < args.methods.size(); ++i) std::printf("---|");
    std::printf("---|\n");
    auto row = [&](const char* name, auto getter, const std::string& crb) {
      std::printf("| %s |", name);
      for (const auto& st : stats) std::printf(" %s |", getter(st).c_str());
      std::printf(" %s |\n", crb.c_str());
    };
    auto pct = [](int a, int b) { return b > 0 ? fmt(100.0 * a / b, 1) : std::string("–"); };
    row(
        "recall %", [&](const MethodStats& s) { return pct(s.tp, s.truth_visible); }, "");
    row(
        "precision %", [&](const MethodStats& s) { return pct(s.tp, s.tp + s.fp); }, "");
    row(
        "best label valid %",
        [&](const MethodStats& s) { return pct(s.best_valid, s.scenes_with_truth); }, "");
    row(
        "true / false positives (visible truth)",
        [&](const MethodStats& s) {
          return std::to_string(s.tp) + " / " + std::to_string(s.fp) + " (" +
                 std::to_string(s.truth_visible) + ")";
        },
        "");
    row(
        "false positives: labels at most 1 % hidden",
        [&](const MethodStats& s) { return std::to_string(s.fp_nearly_visible); }, "");
    row(
        "true positives of another outline (size off > 25 %)",
        [&](const MethodStats& s) { return std::to_string(s.wrong_size); }, "");
    // Recall and precision with those counted as what they are: a miss and a false positive.
    row(
        "recall, the label's own outline %",
        [&](const MethodStats& s) { return pct(s.tp - s.wrong_size, s.truth_visible); }, "");
    row(
        "precision, the label's own outline %",
        [&](const MethodStats& s) { return pct(s.tp - s.wrong_size, s.tp + s.fp); }, "");
    row(
        "centroid error mean (mm)", [&](const MethodStats& s) { return fmt(mean(s.centroid), 3); },
        "");
    // A box's outline counts as its label found, but its centre is the box's: how much of the
    // mean above that is.
    row(
        "centroid error mean, the label's own outline (mm)",
        [&](const MethodStats& s) { return fmt(mean(s.centroid_own), 3); }, "");
    row(
        "centroid error median (mm)",
        [&](const MethodStats& s) { return fmt(median(s.centroid), 3); }, "");
    row(
        "centroid error p95 (mm)",
        [&](const MethodStats& s) { return fmt(percentile(s.centroid, 0.95), 3); }, "");
    row(
        "centroid error rms (mm)", [&](const MethodStats& s) { return fmt(rms(s.centroid), 3); },
        fmt(bound_rms(&LabelBound::centroid_mm), 3));
    row(
        "paper distance error mean (mm)",
        [&](const MethodStats& s) { return fmt(mean(s.distance), 3); }, "");
    row(
        "paper distance error rms (mm)",
        [&](const MethodStats& s) { return fmt(rms(s.distance), 3); },
        fmt(bound_rms(&LabelBound::distance_mm), 3));
    row(
        "normal error mean (deg)", [&](const MethodStats& s) { return fmt(mean(s.normal), 3); },
        "");
    row(
        "normal error rms (deg)", [&](const MethodStats& s) { return fmt(rms(s.normal), 3); },
        fmt(bound_rms(&LabelBound::normal_deg), 3));
    row(
        "in-plane axis error mean (deg)",
        [&](const MethodStats& s) { return fmt(mean(s.in_plane), 3); }, "");
    row(
        "in-plane axis error rms (deg)",
        [&](const MethodStats& s) { return fmt(rms(s.in_plane), 3); },
        fmt(bound_rms(&LabelBound::in_plane_deg), 3));
    row(
        "disparity at centroid (px)", [&](const MethodStats&) { return std::string("–"); },
        fmt(bound_rms(&LabelBound::disparity_px), 4));
    row(
        "median detect (ms)", [&](const MethodStats& s) { return fmt(median(s.t_detect), 1); }, "");
    row(
        "median match (ms)", [&](const MethodStats& s) { return fmt(median(s.t_match), 1); }, "");
    row(
        "median reconstruct (ms)",
        [&](const MethodStats& s) { return fmt(median(s.t_reconstruct), 1); }, "");
    row(
        "median refine (ms)", [&](const MethodStats& s) { return fmt(median(s.t_refine), 1); }, "");
    row(
        "median total (ms)", [&](const MethodStats& s) { return fmt(median(s.t_total), 1); }, "");
    row(
        "median CPU time, all threads (ms)",
        [&](const MethodStats& s) { return fmt(median(s.t_cpu), 1); }, "");
    std::printf("\n| recall by kind of label, %% (found / fully visible) |");
    for (const auto& m : args.methods) std::printf(" %s |", m.c_str());
    std::printf("\n|---|");
    for (size_t i = 0; i < args.methods.size(); ++i) std::printf("---|");
    std::printf("\n");
    for (size_t k = 0; k < kLabelKinds.size(); ++k) {
      std::printf("| %s |", kLabelKinds[k].name);
      for (const auto& st : stats)
        std::printf(" %s (%d / %d) |", pct(st.kind_found[k], st.kind_visible[k]).c_str(),
                    st.kind_found[k], st.kind_visible[k]);
      std::printf("\n");
    }
    if (stats.size() == 2)
      std::printf("\nspeed ratio paper/fast (median total): %.1fx\n",
                  median(stats[1].t_total) / median(stats[0].t_total));
    for (size_t i = 0; i < stats.size(); ++i)
      if (stats[i].failed_runs)
        std::printf("\n%s: %d runs returned ok=false\n", args.methods[i].c_str(),
                    stats[i].failed_runs);
    std::printf("\n");
  }
  if (args.repeatability) {
    std::printf("## Repeatability (close geometry, one scene, 20 renders with fresh noise)\n\n");
    std::printf(
        "| method | labels | centroid std (mm) | normal std (deg) | in-plane std (deg) |\n");
    std::printf("|---|---|---|---|---|\n");
    const std::vector<Scene> renders = repeat_renders(args.seed * 1000 + 7, 20, options);
    for (const auto& m : args.methods) {
      const Repeat r = repeatability(m, renders);
      std::printf("| %s | %d | %s | %s | %s |\n", m.c_str(), r.labels,
                  fmt(r.centroid_std_mm, 4).c_str(), fmt(r.normal_std_deg, 4).c_str(),
                  fmt(r.in_plane_std_deg, 4).c_str());
    }
    std::printf("\n(median over the labels found in at least 15 of the 20 runs)\n");
  }
  return 0;
}
