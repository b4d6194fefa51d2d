// SPDX-License-Identifier: Apache-2.0
// Ray-casting renderer for labelled box tops seen by a calibrated, distorted stereo rig.
//
// Written by hand because no Debian library renders through OpenCV's distortion model with exact
// ground truth: every sample is a distorted pixel position, undistorted with cv::undistortPoints,
// cast as a ray into the scene and shaded from the nearest plane it hits.
#include "tests/support/scene_renderer.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <tuple>

namespace labelpose::testing {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kPrintTexelMm = 0.25;  // finer than a supersample at the closest geometry
constexpr double kCardTexelMm = 1.0;
constexpr double kFloorTexelMm = 4.0;
constexpr int kBorderPx = 3;  // a label closer than this to the image edge is not fully visible

std::uint64_t splitmix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Distributions written out so a seed gives the same scene with any standard library.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(splitmix(seed)) {}
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int integer(int lo, int hi) {  // inclusive
    return lo + static_cast<int>(std::min<double>(uniform() * (hi - lo + 1), hi - lo));
  }
  bool chance(double p) { return uniform() < p; }
  double normal() {  // Box-Muller; the second value is dropped to keep the stream simple
    double u1 = uniform();
    const double u2 = uniform();
    if (u1 < 1e-300) u1 = 1e-300;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  std::uint64_t next() { return engine_(); }

 private:
  std::mt19937_64 engine_;
};

cv::Vec3d unit(const cv::Vec3d& v) { return v / cv::norm(v); }

// x along the long side, y = z x x, z the normal toward the camera (right-handed).
void make_frame(const cv::Vec3d& normal, double in_plane_rad, cv::Vec3d& x, cv::Vec3d& y) {
  const cv::Vec3d n = unit(normal);
  cv::Vec3d ref{1, 0, 0};
  if (std::abs(n.dot(ref)) > 0.9) ref = {0, 1, 0};
  const cv::Vec3d e1 = unit(ref - n.dot(ref) * n);
  const cv::Vec3d e2 = n.cross(e1);
  x = std::cos(in_plane_rad) * e1 + std::sin(in_plane_rad) * e2;
  y = n.cross(x);
}

// A box top: a rectangle [umin,umax]x[vmin,vmax] in the plane through `origin` spanned by ax, ay,
// optionally carrying a label of L x S centred on `origin`.
struct Surface {
  cv::Vec3d origin, ax, ay, n;
  double umin = 0, umax = 0, vmin = 0, vmax = 0;
  cv::Mat card;  // CV_32F albedo, kCardTexelMm, texel (0,0) at (umin, vmin)
  int label = -1;
  double L = 0, S = 0, cut_leg = 0;
  int cut = -1;
  cv::Mat print;  // CV_32F albedo, kPrintTexelMm, texel (0,0) at (-L/2, -S/2)
  double shade = 1;
};

struct Floor {
  cv::Vec3d origin, ax, ay, n;
  cv::Mat tex;  // CV_32F, centred on origin
  double shade = 1;
};

struct World {
  std::vector<Surface> surfaces;
  Floor floor;
  double light_base = 1, light_gx = 0, light_gy = 0;  // illumination over the scene, per metre
};

float bilinear_clamped(const cv::Mat& tex, double fx, double fy) {
  fx = std::clamp(fx, 0.0, tex.cols - 1.001);
  fy = std::clamp(fy, 0.0, tex.rows - 1.001);
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const double ax = fx - x0, ay = fy - y0;
  const float* r0 = tex.ptr<float>(y0);
  const float* r1 = tex.ptr<float>(y0 + 1);
  return static_cast<float>((1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x0 + 1]) +
                            ay * ((1 - ax) * r1[x0] + ax * r1[x0 + 1]));
}

bool inside_label(const Surface& s, double u, double v) {
  if (std::abs(u) > s.L / 2 || std::abs(v) > s.S / 2) return false;
  if (s.cut < 0) return true;
  static constexpr std::array<int, 4> su{-1, 1, 1, -1}, sv{-1, -1, 1, 1};
  return (s.L / 2 - su[s.cut] * u) + (s.S / 2 - sv[s.cut] * v) >= s.cut_leg;
}

// Smooth noise texture with unit standard deviation (blurred white noise).
cv::Mat smooth_noise(Rng& rng, int rows, int cols, double blur_texels) {
  cv::Mat m(rows, cols, CV_32F);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) m.at<float>(r, c) = static_cast<float>(rng.normal());
  cv::GaussianBlur(m, m, cv::Size(), blur_texels, blur_texels, cv::BORDER_REFLECT);
  cv::Scalar mean, sd;
  cv::meanStdDev(m, mean, sd);
  m = (m - mean[0]) / std::max(sd[0], 1e-9);
  return m;
}

cv::Mat make_cardboard(Rng& rng, double width_mm, double height_mm) {
  const int cols = static_cast<int>(std::ceil(width_mm / kCardTexelMm)) + 2;
  const int rows = static_cast<int>(std::ceil(height_mm / kCardTexelMm)) + 2;
  const double base = rng.uniform(110, 160);
  cv::Mat tex = smooth_noise(rng, rows, cols, 1.2) * rng.uniform(2.5, 5.0) + base;
  tex += smooth_noise(rng, rows, cols, 8.0) * rng.uniform(2.0, 5.0);  // blotches
  // Fibres: short thin streaks, mostly along one direction like corrugated board.
  const double dir = rng.uniform(0, std::numbers::pi);
  const int fibres = rng.integer(20, 60);
  for (int i = 0; i < fibres; ++i) {
    const double a = dir + rng.uniform(-0.3, 0.3), len = rng.uniform(4, 25);
    const cv::Point2d p(rng.uniform(0, cols), rng.uniform(0, rows));
    const cv::Point2d q = p + cv::Point2d(std::cos(a), std::sin(a)) * len;
    cv::line(tex, p, q, cv::Scalar(base + rng.uniform(-10, 8)), 1, cv::LINE_8);
  }
  if (rng.chance(0.3)) {  // packing tape band, low contrast
    const double y0 = rng.uniform(0, rows), h = rng.uniform(30, 50);
    cv::Mat band = tex.rowRange(std::clamp(static_cast<int>(y0), 0, rows - 1),
                                std::clamp(static_cast<int>(y0 + h), 1, rows));
    band += rng.uniform(8, 18);
  }
  return tex;
}

// Printed content of a label: text-like rows of glyph blobs, a barcode, a logo, maybe a frame.
cv::Mat make_print(Rng& rng, double L, double S, int cut, double cut_leg) {
  const double s = kPrintTexelMm;
  const int cols = static_cast<int>(std::ceil(L / s)) + 2;
  const int rows = static_cast<int>(std::ceil(S / s)) + 2;
  cv::Mat ink(rows, cols, CV_8U, cv::Scalar(0));  // coverage 0..255, drawn anti-aliased
  auto px = [s](double mm) { return mm / s; };
  constexpr int kShift = 4;  // sub-texel precision for cv drawing
  auto pt = [&](double u_mm, double v_mm) {
    return cv::Point(static_cast<int>(std::lround(px(u_mm) * (1 << kShift))),
                     static_cast<int>(std::lround(px(v_mm) * (1 << kShift))));
  };
  auto fill_rect = [&](double u0, double v0, double u1, double v1) {
    const std::array<cv::Point, 4> poly{pt(u0, v0), pt(u1, v0), pt(u1, v1), pt(u0, v1)};
    cv::fillConvexPoly(ink, poly.data(), 4, cv::Scalar(255), cv::LINE_AA, kShift);
  };
  const double margin = std::max(2.5, rng.uniform(0.04, 0.07) * L);
  if (rng.chance(0.4)) {  // thin frame line
    const double inset = margin * 0.5, t = rng.uniform(0.3, 0.6);
    fill_rect(inset, inset, L - inset, inset + t);
    fill_rect(inset, S - inset - t, L - inset, S - inset);
    fill_rect(inset, inset, inset + t, S - inset);
    fill_rect(L - inset - t, inset, L - inset, S - inset);
  }
  const double u_lo = margin, u_hi = L - margin, v_lo = margin, v_hi = S - margin;
  const double content_h = v_hi - v_lo, content_w = u_hi - u_lo;
  double text_u0 = u_lo, text_v_hi = v_hi;
  if (rng.chance(0.7)) {  // logo block, sometimes with a paper-coloured inner disc
    const double side = rng.uniform(0.25, 0.4) * content_h;
    fill_rect(u_lo, v_lo, u_lo + side, v_lo + side);
    if (rng.chance(0.5))
      cv::circle(ink, pt(u_lo + side / 2, v_lo + side / 2),
                 static_cast<int>(px(side * 0.3) * (1 << kShift)), cv::Scalar(0), -1, cv::LINE_AA,
                 kShift);
    text_u0 = u_lo + side + 1.5;
  }
  if (rng.chance(0.8)) {  // barcode along the bottom
    const double h = rng.uniform(0.22, 0.35) * content_h;
    const double w = rng.uniform(0.5, 0.85) * content_w;
    double u = u_lo + rng.uniform(0, content_w - w);
    const double u_end = u + w;
    while (u < u_end) {
      const double bar = rng.uniform(0.3, 1.0);
      fill_rect(u, v_hi - h, std::min(u + bar, u_end), v_hi);
      u += bar + rng.uniform(0.3, 1.0);
    }
    text_v_hi = v_hi - h - 1.0;
  }
  // Text rows: glyph blobs with word gaps and ragged line ends.
  const double row_h = rng.uniform(1.6, 3.0);
  for (double v = v_lo; v + row_h <= text_v_hi; v += row_h * rng.uniform(1.3, 1.7)) {
    const double glyph_h = row_h * 0.75;
    const double u_start = (v < v_lo + content_h * 0.4) ? text_u0 : u_lo;
    const double u_stop = u_start + (u_hi - u_start) * rng.uniform(0.5, 1.0);
    int in_word = rng.integer(2, 8);
    for (double u = u_start; u < u_stop;) {
      const double gw = glyph_h * rng.uniform(0.45, 0.85);
      const double top = v + glyph_h * (rng.chance(0.2) ? rng.uniform(0.0, 0.25) : 0.2);
      switch (rng.integer(0, 3)) {
        case 0:
          fill_rect(u, top, u + gw, v + glyph_h);
          break;
        case 1:
          cv::ellipse(ink, pt(u + gw / 2, (top + v + glyph_h) / 2),
                      cv::Size(static_cast<int>(px(gw / 2) * 16),
                               static_cast<int>(px((v + glyph_h - top) / 2) * 16)),
                      0, 0, 360, cv::Scalar(255), -1, cv::LINE_AA, kShift);
          break;
        case 2:  // two strokes
          fill_rect(u, top, u + gw * 0.35, v + glyph_h);
          fill_rect(u + gw * 0.65, top, u + gw, v + glyph_h);
          break;
        default:  // stroke with a bar
          fill_rect(u + gw * 0.3, top, u + gw * 0.65, v + glyph_h);
          fill_rect(u, top, u + gw, top + glyph_h * 0.3);
          break;
      }
      u += gw + glyph_h * 0.25;
      if (--in_word == 0) {
        u += glyph_h * 0.8;
        in_word = rng.integer(2, 8);
      }
    }
  }
  if (cut >= 0) {  // keep the print clear of the chamfer
    static constexpr std::array<int, 4> su{-1, 1, 1, -1}, sv{-1, -1, 1, 1};
    const double reach = cut_leg + margin;
    const double cu = su[cut] < 0 ? 0 : L, cv_ = sv[cut] < 0 ? 0 : S;
    const std::array<cv::Point, 3> tri{pt(cu, cv_), pt(cu - su[cut] * reach, cv_),
                                       pt(cu, cv_ - sv[cut] * reach)};
    cv::fillConvexPoly(ink, tri.data(), 3, cv::Scalar(0), cv::LINE_AA, kShift);
  }
  const double paper = rng.uniform(200, 240);
  const double dark = rng.uniform(20, 90);
  cv::Mat albedo;
  ink.convertTo(albedo, CV_32F, -(paper - dark) / 255.0, paper);
  albedo += smooth_noise(rng, rows, cols, 2.0) * 1.0f;  // paper grain
  return albedo;
}

// Undistorted normalised coordinates at the pixel corners (x-0.5, y-0.5), (w+1)x(h+1), cached
// because every scene of a rig shares them.
std::shared_ptr<const cv::Mat> corner_grid(const cv::Matx33d& M, const cv::Mat& D, int w, int h) {
  static std::mutex mutex;
  static std::map<std::vector<double>, std::shared_ptr<const cv::Mat>> cache;
  std::vector<double> key(M.val, M.val + 9);
  for (int i = 0; i < static_cast<int>(D.total()); ++i) key.push_back(D.at<double>(i));
  key.push_back(w);
  key.push_back(h);
  {
    std::lock_guard lock(mutex);
    if (auto it = cache.find(key); it != cache.end()) return it->second;
  }
  cv::Mat src((h + 1) * (w + 1), 1, CV_64FC2);
  for (int y = 0; y <= h; ++y)
    for (int x = 0; x <= w; ++x) src.at<cv::Vec2d>(y * (w + 1) + x) = cv::Vec2d(x - 0.5, y - 0.5);
  cv::Mat dst;
  // The default 5 iterations leave ~0.01 px at the corners; iterate to machine precision.
  cv::undistortPoints(
      src, dst, M, D, cv::noArray(), cv::noArray(),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-12));
  auto grid = std::make_shared<cv::Mat>(dst.reshape(2, h + 1));
  std::lock_guard lock(mutex);
  cache.emplace(key, grid);
  return grid;
}

struct Camera {
  std::shared_ptr<const cv::Mat> grid;  // CV_64FC2 (h+1)x(w+1)
  cv::Matx33d left_from_cam;
  cv::Vec3d origin_in_left;
  double vignetting = 0.1;
  cv::Matx33d M;
  cv::Mat D;
  cv::Vec3d rvec_cam_from_left, tvec_cam_from_left;
};

struct Hit {
  int surface = -2;  // -1 floor
  float value = 0;
};

struct PixelBox {
  int x0, y0, x1, y1;
};

std::vector<cv::Point2d> project(const Camera& cam, const std::vector<cv::Vec3d>& pts_in_left) {
  std::vector<cv::Point2d> out;
  cv::projectPoints(pts_in_left, cam.rvec_cam_from_left, cam.tvec_cam_from_left, cam.M, cam.D, out);
  return out;
}

std::array<cv::Vec3d, 4> box_corners(const Surface& s) {
  return {s.origin + s.umin * s.ax + s.vmin * s.ay, s.origin + s.umax * s.ax + s.vmin * s.ay,
          s.origin + s.umax * s.ax + s.vmax * s.ay, s.origin + s.umin * s.ax + s.vmax * s.ay};
}

PixelBox pixel_box(const Camera& cam, const Surface& s, int w, int h, bool label_only = false) {
  auto c = box_corners(s);
  if (label_only) {
    Surface l = s;
    l.umin = -s.L / 2, l.umax = s.L / 2, l.vmin = -s.S / 2, l.vmax = s.S / 2;
    c = box_corners(l);
  }
  const auto p = project(cam, {c.begin(), c.end()});
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (const auto& q : p) {
    x0 = std::min(x0, q.x), y0 = std::min(y0, q.y), x1 = std::max(x1, q.x), y1 = std::max(y1, q.y);
  }
  constexpr double kPad = 4;  // distortion bends the projected edges slightly
  return {std::max(0, static_cast<int>(std::floor(x0 - kPad))),
          std::max(0, static_cast<int>(std::floor(y0 - kPad))),
          std::min(w - 1, static_cast<int>(std::ceil(x1 + kPad))),
          std::min(h - 1, static_cast<int>(std::ceil(y1 + kPad)))};
}

// Renders the radiance seen by one camera (before blur, gain and noise) and counts, per label, the
// pixels another surface hides (their centre's ray meets it first).
cv::Mat render_radiance(const World& world, const Camera& cam, int w, int h,
                        std::vector<int>& label_occluded_px, int label_count) {
  std::vector<PixelBox> boxes, label_boxes;
  for (const auto& s : world.surfaces) {
    boxes.push_back(pixel_box(cam, s, w, h));
    label_boxes.push_back(s.label >= 0 ? pixel_box(cam, s, w, h, true) : PixelBox{1, 1, 0, 0});
  }
  auto occluded = std::make_unique<std::atomic<int>[]>(std::max(label_count, 1));
  for (int i = 0; i < label_count; ++i) occluded[i] = 0;
  cv::Mat radiance(h, w, CV_32F);
  const cv::Mat& grid = *cam.grid;
  const double half_diag2 = (w * w + h * h) / 4.0;
  const int ns = static_cast<int>(world.surfaces.size());

  cv::parallel_for_(cv::Range(0, h), [&](const cv::Range& range) {
    std::vector<int> row_cands, cands;
    for (int y = range.start; y < range.end; ++y) {
      row_cands.clear();
      for (int i = 0; i < ns; ++i)
        if (boxes[i].y0 <= y && y <= boxes[i].y1) row_cands.push_back(i);
      const cv::Vec2d* g0 = grid.ptr<cv::Vec2d>(y);
      const cv::Vec2d* g1 = grid.ptr<cv::Vec2d>(y + 1);
      float* out = radiance.ptr<float>(y);
      for (int x = 0; x < w; ++x) {
        cands.clear();
        bool near_label = false;
        for (int i : row_cands)
          if (boxes[i].x0 <= x && x <= boxes[i].x1) {
            cands.push_back(i);
            const PixelBox& lb = label_boxes[i];
            near_label |= lb.x0 <= x && x <= lb.x1 && lb.y0 <= y && y <= lb.y1;
          }
        // Shades one sample at fractional position (fx, fy) inside the pixel.
        auto sample = [&](double fx, double fy, bool check_occlusion) {
          const cv::Vec2d nrm = (1 - fy) * ((1 - fx) * g0[x] + fx * g0[x + 1]) +
                                fy * ((1 - fx) * g1[x] + fx * g1[x + 1]);
          const cv::Vec3d d = cam.left_from_cam * cv::Vec3d(nrm[0], nrm[1], 1.0);
          const cv::Vec3d& o = cam.origin_in_left;
          double best_t = 1e18, bu = 0, bv = 0;
          int best = -1;
          for (int i : cands) {
            const Surface& s = world.surfaces[i];
            const double den = s.n.dot(d);
            if (std::abs(den) < 1e-12) continue;
            const double t = s.n.dot(s.origin - o) / den;
            if (t <= 0 || t >= best_t) continue;
            const cv::Vec3d rel = o + t * d - s.origin;
            const double u = s.ax.dot(rel), v = s.ay.dot(rel);
            if (u < s.umin || u > s.umax || v < s.vmin || v > s.vmax) continue;
            best_t = t, bu = u, bv = v, best = i;
          }
          Hit hit;
          cv::Vec3d point;
          double shade;
          if (best >= 0) {
            const Surface& s = world.surfaces[best];
            point = o + best_t * d;
            shade = s.shade;
            if (s.label >= 0 && inside_label(s, bu, bv)) {
              hit.value = bilinear_clamped(s.print, (bu + s.L / 2) / kPrintTexelMm,
                                           (bv + s.S / 2) / kPrintTexelMm);
              hit.surface = best + ns;  // label and its box top are different materials
            } else {
              hit.value = bilinear_clamped(s.card, (bu - s.umin) / kCardTexelMm,
                                           (bv - s.vmin) / kCardTexelMm);
              hit.surface = best;
            }
          } else {
            const Floor& f = world.floor;
            const double t = f.n.dot(f.origin - o) / f.n.dot(d);
            point = o + t * d;
            const cv::Vec3d rel = point - f.origin;
            hit.value = bilinear_clamped(f.tex, f.ax.dot(rel) / kFloorTexelMm + f.tex.cols / 2.0,
                                         f.ay.dot(rel) / kFloorTexelMm + f.tex.rows / 2.0);
            hit.surface = -1;
            shade = f.shade;
          }
          if (check_occlusion) {
            for (int i : cands) {
              const Surface& s = world.surfaces[i];
              if (s.label < 0 || i == best) continue;
              const double den = s.n.dot(d);
              if (std::abs(den) < 1e-12) continue;
              const double t = s.n.dot(s.origin - o) / den;
              if (t <= 0) continue;
              const cv::Vec3d rel = o + t * d - s.origin;
              if (inside_label(s, s.ax.dot(rel), s.ay.dot(rel)))
                occluded[s.label].fetch_add(1, std::memory_order_relaxed);
            }
          }
          const double light = world.light_base * (1 + world.light_gx * point[0] / 1000 +
                                                   world.light_gy * point[1] / 1000);
          hit.value = static_cast<float>(hit.value * light * shade);
          return hit;
        };
        double sum = 0;
        int count = 0;
        bool done = false;
        if (!near_label) {  // 2x2 first; refine only where the samples disagree
          std::array<Hit, 4> hs{sample(0.25, 0.25, false), sample(0.75, 0.25, false),
                                sample(0.25, 0.75, false), sample(0.75, 0.75, false)};
          if (hs[0].surface == hs[1].surface && hs[0].surface == hs[2].surface &&
              hs[0].surface == hs[3].surface) {
            sum = hs[0].value + hs[1].value + hs[2].value + hs[3].value;
            count = 4;
            done = true;
          }
        }
        if (!done) {
          for (int j = 0; j < 4; ++j)
            for (int i = 0; i < 4; ++i) sum += sample((i + 0.5) / 4, (j + 0.5) / 4, false).value;
          count = 16;
        }
        if (near_label) sample(0.5, 0.5, true);
        const double dx = x - w / 2.0, dy = y - h / 2.0;
        out[x] = static_cast<float>(sum / count *
                                    (1 - cam.vignetting * (dx * dx + dy * dy) / half_diag2));
      }
    }
  });
  label_occluded_px.assign(label_count, 0);
  for (int i = 0; i < label_count; ++i) label_occluded_px[i] = occluded[i].load();
  return radiance;
}

cv::Mat develop(const cv::Mat& radiance, double blur_sigma, double gain, double offset,
                double noise_sigma, std::uint64_t seed) {
  cv::Mat blurred;
  if (blur_sigma > 0)
    cv::GaussianBlur(radiance, blurred, cv::Size(), blur_sigma, blur_sigma, cv::BORDER_REFLECT);
  else
    blurred = radiance;
  cv::Mat out(radiance.size(), CV_8U);
  cv::parallel_for_(cv::Range(0, radiance.rows), [&](const cv::Range& range) {
    for (int y = range.start; y < range.end; ++y) {
      Rng rng(seed ^
              splitmix(static_cast<std::uint64_t>(y) + 0x51ED));  // per row: thread-independent
      const float* in = blurred.ptr<float>(y);
      auto* o = out.ptr<std::uint8_t>(y);
      for (int x = 0; x < radiance.cols; ++x) {
        const double v = gain * in[x] + offset + noise_sigma * rng.normal();
        o[x] = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
      }
    }
  });
  return out;
}

Camera make_camera(const StereoCalibration& calib, bool right, int w, int h) {
  Camera cam;
  cam.M = right ? calib.M2 : calib.M1;
  cam.D = (right ? calib.D2 : calib.D1).clone();
  cam.grid = corner_grid(cam.M, cam.D, w, h);
  if (right) {
    cam.left_from_cam = calib.R.t();
    cam.origin_in_left = calib.right_centre_in_left();
    cv::Rodrigues(cv::Mat(calib.R), cam.rvec_cam_from_left);
    cam.tvec_cam_from_left = calib.T;
    cam.vignetting = 0.14;
  } else {
    cam.left_from_cam = cv::Matx33d::eye();
    cam.origin_in_left = {0, 0, 0};
    cam.rvec_cam_from_left = {0, 0, 0};
    cam.tvec_cam_from_left = {0, 0, 0};
    cam.vignetting = 0.10;
  }
  return cam;
}

double shade_for(const cv::Vec3d& n) {
  // A broad light above and behind the cameras: tilted faces get a little darker.
  static const cv::Vec3d to_light = unit(cv::Vec3d(-0.15, -0.35, -1.0));
  return 0.78 + 0.22 * std::max(0.0, std::abs(n.dot(to_light)));
}

Surface make_label_surface(Rng& rng, const cv::Vec3d& centroid, const cv::Vec3d& normal,
                           double in_plane_rad, double L, double S, int cut, double cut_leg,
                           int label_index) {
  Surface s;
  s.origin = centroid;
  s.n = unit(normal);
  make_frame(s.n, in_plane_rad, s.ax, s.ay);
  s.L = L, s.S = S, s.cut = cut, s.cut_leg = cut_leg, s.label = label_index;
  s.umin = -L / 2 - rng.uniform(8, 35);
  s.umax = L / 2 + rng.uniform(8, 35);
  s.vmin = -S / 2 - rng.uniform(8, 35);
  s.vmax = S / 2 + rng.uniform(8, 35);
  s.shade = shade_for(s.n);
  return s;
}

// Textures are made only for placed boxes: most random placements are rejected.
void paint(Rng& rng, Surface& s) {
  s.card = make_cardboard(rng, s.umax - s.umin, s.vmax - s.vmin);
  if (s.label >= 0) s.print = make_print(rng, s.L, s.S, s.cut, s.cut_leg);
}

TruthLabel truth_of(const Surface& s, const Camera& left, const Camera& right) {
  TruthLabel t;
  LabelPose& p = t.pose;
  p.centroid_mm = s.origin;
  p.x_axis = s.ax, p.y_axis = s.ay, p.z_axis = s.n;
  const double hl = s.L / 2, hs = s.S / 2;
  p.corners_mm = {s.origin - hl * s.ax - hs * s.ay, s.origin + hl * s.ax - hs * s.ay,
                  s.origin + hl * s.ax + hs * s.ay, s.origin - hl * s.ax + hs * s.ay};
  const std::vector<cv::Vec3d> c(p.corners_mm.begin(), p.corners_mm.end());
  const auto pl = project(left, c), pr = project(right, c);
  for (int i = 0; i < 4; ++i) p.corners_left_px[i] = pl[i], p.corners_right_px[i] = pr[i];
  p.long_side_mm = s.L, p.short_side_mm = s.S;
  p.cut_corner = s.cut >= 0;
  t.cut_corner_index = s.cut;
  t.cut_leg_mm = s.cut_leg;
  return t;
}

bool inside_image(const std::array<cv::Point2d, 4>& px, int w, int h, double margin) {
  return std::all_of(px.begin(), px.end(), [&](const cv::Point2d& p) {
    return p.x >= margin && p.y >= margin && p.x <= w - 1 - margin && p.y <= h - 1 - margin;
  });
}

Floor make_floor(Rng& rng, const RigGeometry& rig) {
  Floor f;
  const double tilt = rng.uniform(0, 5) * kDeg, az = rng.uniform(0, 2 * std::numbers::pi);
  f.n = cv::Vec3d(std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), -std::cos(tilt));
  f.origin = {0, 0, rig.distance_max_mm + rng.uniform(150, 300)};
  make_frame(f.n, 0, f.ax, f.ay);
  // 4 m square: wider than the view of the floor at any rig distance we render.
  f.tex = smooth_noise(rng, 1000, 1000, 1.5) * 5.0 + rng.uniform(55, 85);
  f.shade = 1;
  return f;
}

// Builds cameras, renders both images and the truth from a finished world.
Scene finish(const RigGeometry& rig, const SceneOptions& options, World& world,
             std::uint64_t seed) {
  Scene scene;
  scene.rig = rig;
  scene.options = options;
  scene.calib = rig.calibration();
  const int w = rig.width, h = rig.height;
  const Camera left = make_camera(scene.calib, false, w, h);
  const Camera right = make_camera(scene.calib, true, w, h);
  int label_count = 0;
  for (const auto& s : world.surfaces) label_count = std::max(label_count, s.label + 1);
  std::vector<int> occ_left, occ_right;
  const cv::Mat rad_left = render_radiance(world, left, w, h, occ_left, label_count);
  const cv::Mat rad_right = render_radiance(world, right, w, h, occ_right, label_count);
  const std::uint64_t noise_seed =
      options.noise_seed != 0 ? splitmix(options.noise_seed ^ 0xA5A5) : seed;
  scene.left = develop(rad_left, options.blur_sigma_left, 1.0, 0.0, options.noise_sigma,
                       splitmix(noise_seed ^ 0x1EF7));
  scene.right = develop(rad_right, options.blur_sigma_right, options.gain_right,
                        options.offset_right, options.noise_sigma, splitmix(noise_seed ^ 0x7164));
  scene.labels.resize(label_count);
  for (const auto& s : world.surfaces) {
    if (s.label < 0) continue;
    TruthLabel t = truth_of(s, left, right);
    t.occluded_px_left = occ_left[s.label];
    t.occluded_px_right = occ_right[s.label];
    t.inside_images = inside_image(t.pose.corners_left_px, w, h, kBorderPx) &&
                      inside_image(t.pose.corners_right_px, w, h, kBorderPx);
    t.fully_visible = occ_left[s.label] == 0 && occ_right[s.label] == 0 && t.inside_images;
    scene.labels[s.label] = t;
  }
  return scene;
}

void set_lighting(Rng& rng, World& world) {
  world.light_base = rng.uniform(0.92, 1.0);
  world.light_gx = rng.uniform(-0.12, 0.12);
  world.light_gy = rng.uniform(-0.12, 0.12);
}

std::vector<cv::Point2f> quad_px(const Camera& cam, const Surface& s, double grow_mm) {
  Surface g = s;
  g.umin -= grow_mm, g.vmin -= grow_mm, g.umax += grow_mm, g.vmax += grow_mm;
  const auto c = box_corners(g);
  const auto p = project(cam, {c.begin(), c.end()});
  std::vector<cv::Point2f> out;
  for (const auto& q : p) out.emplace_back(static_cast<float>(q.x), static_cast<float>(q.y));
  return out;
}

bool overlaps(const std::vector<cv::Point2f>& a, const std::vector<cv::Point2f>& b) {
  std::vector<cv::Point2f> inter;
  return cv::intersectConvexConvex(a, b, inter, true) > 0;
}

}  // namespace

RigGeometry RigGeometry::paper() { return RigGeometry{}; }

RigGeometry RigGeometry::close() {
  RigGeometry r;
  r.baseline_mm = 100;
  r.distance_min_mm = 700;
  r.distance_max_mm = 1000;
  return r;
}

StereoCalibration RigGeometry::calibration() const {
  StereoCalibration c;
  const double f = focal_px;
  c.M1 =
      cv::Matx33d(f, 0, width / 2.0 - 0.5 + 6.2, 0, f * 1.0005, height / 2.0 - 0.5 - 4.3, 0, 0, 1);
  c.M2 = cv::Matx33d(f * 1.004, 0, width / 2.0 - 0.5 - 5.1, 0, f * 1.0043, height / 2.0 - 0.5 + 3.6,
                     0, 0, 1);
  c.D1 = (cv::Mat_<double>(1, 5) << k1, k2, 0.0004, -0.0003, 0.0);
  c.D2 = (cv::Mat_<double>(1, 5) << k1 * 1.06, k2 * 0.92, -0.0002, 0.0005, 0.0);
  cv::Mat R;
  cv::Rodrigues(cv::Vec3d(0.0035, -0.0060, 0.0020), R);
  c.R = cv::Matx33d(R);
  const cv::Vec3d right_centre_in_left = baseline_mm * unit(cv::Vec3d(1, 0.004, -0.006));
  c.T = -(c.R * right_centre_in_left);
  c.image_width = width;
  c.image_height = height;
  return c;
}

Status RigGeometry::validate() const {
  if (width < 64 || height < 64) return Status::Fail("rig: width/height must be >= 64");
  if (!(focal_px > 0)) return Status::Fail("rig: focal_px must be > 0");
  if (!(baseline_mm > 0)) return Status::Fail("rig: baseline_mm must be > 0");
  if (!(distance_min_mm > 0) || !(distance_max_mm >= distance_min_mm))
    return Status::Fail("rig: need 0 < distance_min_mm <= distance_max_mm");
  if (std::abs(k1) > 0.5 || std::abs(k2) > 0.5)
    return Status::Fail("rig: |k1|, |k2| must be <= 0.5");
  return Status::Ok();
}

Status SceneOptions::validate() const {
  if (min_labels < 0 || max_labels < min_labels)
    return Status::Fail("scene: need 0 <= min_labels <= max_labels");
  if (!(min_label_mm >= 10) || !(max_label_mm >= min_label_mm))
    return Status::Fail("scene: need 10 <= min_label_mm <= max_label_mm");
  if (!(max_tilt_deg >= 0 && max_tilt_deg <= 70))
    return Status::Fail("scene: max_tilt_deg in [0,70]");
  if (!(cut_corner_fraction >= 0 && cut_corner_fraction <= 1))
    return Status::Fail("scene: cut_corner_fraction in [0,1]");
  if (!(occluded_fraction >= 0 && occluded_fraction <= 1))
    return Status::Fail("scene: occluded_fraction in [0,1]");
  if (!(noise_sigma >= 0)) return Status::Fail("scene: noise_sigma must be >= 0");
  if (!(blur_sigma_left >= 0) || !(blur_sigma_right >= 0))
    return Status::Fail("scene: blur_sigma_left/right must be >= 0");
  if (!(gain_right > 0)) return Status::Fail("scene: gain_right must be > 0");
  return Status::Ok();
}

Scene render_scene(const RigGeometry& rig, const SceneOptions& options, std::uint64_t seed) {
  if (!rig.validate() || !options.validate())
    return Scene{rig.calibration(), {}, {}, {}, rig, options};
  Rng rng(seed);
  World world;
  set_lighting(rng, world);
  world.floor = make_floor(rng, rig);
  const StereoCalibration calib = rig.calibration();
  const Camera left = make_camera(calib, false, rig.width, rig.height);
  const Camera right = make_camera(calib, true, rig.width, rig.height);
  const int w = rig.width, h = rig.height;

  const int wanted = rng.integer(options.min_labels, options.max_labels);
  const int border_wanted = options.allow_border_labels ? std::max(1, wanted / 10) : 0;
  int border_placed = 0;
  std::vector<std::vector<cv::Point2f>> taken_left, taken_right;
  for (int attempt = 0; attempt < 3000 && static_cast<int>(world.surfaces.size()) < wanted;
       ++attempt) {
    const double L = rng.uniform(options.min_label_mm, options.max_label_mm);
    const double S = L / rng.uniform(1.2, 2.0);
    const double z = rng.uniform(rig.distance_min_mm, rig.distance_max_mm);
    // Mostly flat boxes, a few steep ones: tilt = max * u^1.5.
    const double tilt = options.max_tilt_deg * kDeg * std::pow(rng.uniform(), 1.5);
    const double az = rng.uniform(0, 2 * std::numbers::pi);
    const double in_plane = rng.uniform(0, 2 * std::numbers::pi);
    const bool border = border_placed < border_wanted && rng.chance(0.3);
    const double half_px = 0.5 * L * rig.focal_px / z;
    cv::Point2d c_px;
    if (border) {  // centroid within a fraction of the label of one image edge
      const double off = rng.uniform(-0.35, 0.35) * half_px;
      switch (rng.integer(0, 3)) {
        case 0:
          c_px = {off, rng.uniform(0, h)};
          break;
        case 1:
          c_px = {w - 1 + off, rng.uniform(0, h)};
          break;
        case 2:
          c_px = {rng.uniform(0, w), off};
          break;
        default:
          c_px = {rng.uniform(0, w), h - 1 + off};
          break;
      }
    } else {
      c_px = {rng.uniform(half_px, w - half_px), rng.uniform(half_px, h - half_px)};
    }
    std::vector<cv::Point2d> src{c_px}, nrm;
    cv::undistortPoints(
        src, nrm, left.M, left.D, cv::noArray(), cv::noArray(),
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
    const cv::Vec3d centroid(nrm[0].x * z, nrm[0].y * z, z);
    const cv::Vec3d normal(std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az),
                           -std::cos(tilt));
    // Draw the candidate's randomness from its own stream so rejected tries stay cheap.
    Rng local(rng.next());
    Surface s = make_label_surface(local, centroid, normal, in_plane, L, S, -1, 0,
                                   static_cast<int>(world.surfaces.size()));
    const TruthLabel t = truth_of(s, left, right);
    const bool inside = inside_image(t.pose.corners_left_px, w, h, 8) &&
                        inside_image(t.pose.corners_right_px, w, h, 8);
    if (border == inside) continue;  // border tries must cross an edge, the others must not
    const auto ql = quad_px(left, s, 4), qr = quad_px(right, s, 4);
    bool clash = false;
    for (size_t i = 0; i < taken_left.size() && !clash; ++i)
      clash = overlaps(ql, taken_left[i]) || overlaps(qr, taken_right[i]);
    if (clash) continue;
    taken_left.push_back(ql);
    taken_right.push_back(qr);
    border_placed += border ? 1 : 0;
    paint(local, s);
    world.surfaces.push_back(std::move(s));
  }
  const int n = static_cast<int>(world.surfaces.size());

  // Cut corners on a fixed share of the labels; the print is redrawn to stay clear of the cut.
  const int cuts = static_cast<int>(std::lround(options.cut_corner_fraction * n));
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  for (int i = n - 1; i > 0; --i) std::swap(order[i], order[rng.integer(0, i)]);
  for (int k = 0; k < cuts; ++k) {
    Surface& s = world.surfaces[order[k]];
    s.cut = rng.integer(0, 3);
    s.cut_leg = rng.uniform(0.15, 0.30) * s.S;
    Rng local(rng.next());
    s.print = make_print(local, s.L, s.S, s.cut, s.cut_leg);
  }

  // Occluders: plain closer boxes covering one corner of a chosen label.
  const int occluders = static_cast<int>(std::lround(options.occluded_fraction * n));
  for (int i = n - 1; i > 0; --i) std::swap(order[i], order[rng.integer(0, i)]);
  for (int k = 0, placed = 0; k < n && placed < occluders; ++k) {
    const Surface target = world.surfaces[order[k]];
    const TruthLabel t = truth_of(target, left, right);
    if (!inside_image(t.pose.corners_left_px, w, h, 8)) continue;
    const int corner = rng.integer(0, 3);
    const cv::Vec3d pc = t.pose.corners_mm[corner];
    const cv::Vec3d outward = unit(pc - target.origin);
    const double half = rng.uniform(45, 100), overlap = rng.uniform(0.2, 0.4) * target.S;
    const cv::Vec3d q = pc + outward * (half - overlap);
    const double lift = rng.uniform(60, 160);
    Surface o;
    o.origin = q * ((q[2] - lift) / q[2]);  // slide toward the left camera along the ray
    const double tilt = rng.uniform(0, 15) * kDeg, az = rng.uniform(0, 2 * std::numbers::pi);
    o.n = cv::Vec3d(std::sin(tilt) * std::cos(az), std::sin(tilt) * std::sin(az), -std::cos(tilt));
    make_frame(o.n, rng.uniform(0, 2 * std::numbers::pi), o.ax, o.ay);
    const double half_b = half * rng.uniform(0.7, 1.3);
    o.umin = -half, o.umax = half, o.vmin = -half_b, o.vmax = half_b;
    Rng local(rng.next());
    o.card = make_cardboard(local, 2 * half, 2 * half_b);
    o.shade = shade_for(o.n);
    world.surfaces.push_back(std::move(o));
    ++placed;
  }
  return finish(rig, options, world, seed);
}

Scene render_scene(const RigGeometry& rig, const SceneOptions& options,
                   const std::vector<LabelSpec>& labels, std::uint64_t seed) {
  if (!rig.validate() || !options.validate())
    return Scene{rig.calibration(), {}, {}, {}, rig, options};
  Rng rng(seed);
  World world;
  set_lighting(rng, world);
  world.floor = make_floor(rng, rig);
  for (size_t i = 0; i < labels.size(); ++i) {
    const LabelSpec& spec = labels[i];
    cv::Vec3d n = unit(spec.normal_toward_camera);
    if (n.dot(spec.centroid_mm) > 0) n = -n;
    const double leg = spec.cut_corner_index >= 0 ? rng.uniform(0.15, 0.30) * spec.short_mm : 0;
    Rng local(rng.next());
    Surface s =
        make_label_surface(local, spec.centroid_mm, n, spec.in_plane_deg * kDeg, spec.long_mm,
                           spec.short_mm, spec.cut_corner_index, leg, static_cast<int>(i));
    paint(local, s);
    world.surfaces.push_back(std::move(s));
  }
  return finish(rig, options, world, seed);
}

}  // namespace labelpose::testing
