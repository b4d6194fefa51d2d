// SPDX-License-Identifier: Apache-2.0
// Line-fit refinement of a label quadrilateral: edge profiles across each side, robust line fits.
#include "pipeline/edge_refiner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/calib3d.hpp>
#include <optional>
#include <vector>

#include "pipeline/edge_profile.hpp"
#include "pipeline/image_sampling.hpp"
#include "pipeline/lens_distortion.hpp"

namespace labelpose {

Status EdgeRefinerOptions::validate() const {
  if (!(search_px > 0)) return Status::Fail("edge_refiner.search_px must be > 0");
  if (samples_per_px < 1) return Status::Fail("edge_refiner.samples_per_px must be >= 1");
  if (!(min_gradient >= 0)) return Status::Fail("edge_refiner.min_gradient must be >= 0");
  if (!(corner_margin_fraction >= 0 && corner_margin_fraction < 0.5))
    return Status::Fail("edge_refiner.corner_margin_fraction must be in [0, 0.5)");
  if (!(outlier_px > 0)) return Status::Fail("edge_refiner.outlier_px must be > 0");
  if (!(support_px > 0)) return Status::Fail("edge_refiner.support_px must be > 0");
  if (min_points_per_edge < 2) return Status::Fail("edge_refiner.min_points_per_edge must be >= 2");
  if (!(max_corner_shift_px > 0))
    return Status::Fail("edge_refiner.max_corner_shift_px must be > 0");
  return Status::Ok();
}

namespace {

constexpr double kProfileStepPx = 0.25;
// Half-width of the window around the gradient peak used for the centroid and the blur (px).
constexpr double kWindowPx = 3.0;
// Half-width of the centroid window (px): about two blur sigmas of a typical edge.
constexpr double kCentroidPx = 1.25;
// An outline peak must reach this fraction of the strongest rising edge in its profile's band.
constexpr double kOutlinePeakFraction = 0.35;
// Or this fraction, where ink follows it: a falling edge at least as steep within kInkReachPx
// further inside (paper into a frame line, a bar or text along the outline). Under dim light the
// paper-cardboard step can be a fifth of the paper-ink step behind it (rendered: paper 200-240 on
// cardboard 110-160, ink 20-90, all times the light), and the rule above then takes the ink's
// far edge, a pixel or two inside, for the outline. Bench seeds 1-9: close centroid mean 0.064 ->
// 0.056 mm. Without the falling edge, a weak rise stays noise or an occluder's edge: lowering the
// bar for every profile added false positives there.
constexpr double kInkedOutlinePeakFraction = 0.2;
constexpr double kInkReachPx = 2.5;

// A line n . p = d in ideal (undistorted) pixel coordinates with |n| = 1.
struct Line {
  cv::Point2d normal;
  double d = 0;
};

// Total least squares over the points (centroid + principal direction).
Line fit_line(const std::vector<cv::Point2d>& pts, const std::vector<char>& keep) {
  double sx = 0, sy = 0;
  int n = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!keep[i]) continue;
    sx += pts[i].x;
    sy += pts[i].y;
    ++n;
  }
  const double mx = sx / n, my = sy / n;
  double sxx = 0, sxy = 0, syy = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!keep[i]) continue;
    const double dx = pts[i].x - mx, dy = pts[i].y - my;
    sxx += dx * dx;
    sxy += dx * dy;
    syy += dy * dy;
  }
  // The normal is the eigenvector of the scatter matrix with the smaller eigenvalue.
  const double theta = 0.5 * std::atan2(2 * sxy, sxx - syy);  // direction of the line
  Line line;
  line.normal = cv::Point2d(-std::sin(theta), std::cos(theta));
  line.d = line.normal.x * mx + line.normal.y * my;
  return line;
}

bool intersect(const Line& a, const Line& b, cv::Point2d& p) {
  const double det = a.normal.x * b.normal.y - a.normal.y * b.normal.x;
  if (std::abs(det) < 1e-6) return false;
  p.x = (a.d * b.normal.y - a.normal.y * b.d) / det;
  p.y = (a.normal.x * b.d - a.d * b.normal.x) / det;
  return true;
}

struct EdgeFit {
  bool ok = false;
  Line line;
  double rms_px = 0;
  int inliers = 0;
  int profiles = 0;
  int on_line = 0;      // edge points within support_px of the line
  int longest_gap = 0;  // most consecutive profiles without an edge point
  double blur_px = 0;   // 0 when it could not be measured
};

struct CameraModel {
  cv::Matx33d K;
  cv::Matx33d K_inv;
  cv::Mat dist;
  std::optional<LensDistortion> lens;  // dist, when it has no thin-prism or tilt terms
};

// Ideal pixels (pinhole, no distortion) to raw distorted pixels, in one batch: through
// LensDistortion where it holds the model (three points a profile; cv::projectPoints here was
// 2.5 % of the close geometry's CPU, docs/performance.md, stop 26).
void ideal_to_raw(const std::vector<cv::Point2d>& ideal, const CameraModel& cam,
                  std::vector<cv::Point2d>& raw) {
  std::vector<cv::Point3d> rays(ideal.size());
  for (size_t i = 0; i < ideal.size(); ++i) {
    const cv::Vec3d r = cam.K_inv * cv::Vec3d(ideal[i].x, ideal[i].y, 1.0);
    rays[i] = cv::Point3d(r[0] / r[2], r[1] / r[2], 1.0);
  }
  raw.clear();
  if (rays.empty()) return;
  if (!cam.lens) {
    cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cam.K, cam.dist, raw);
    return;
  }
  raw.resize(rays.size());
  for (size_t i = 0; i < rays.size(); ++i) raw[i] = cam.lens->to_pixel(cam.K, rays[i].x, rays[i].y);
}

// Samples profiles across the side a->b (ideal pixels) and fits a line to their edge points;
// with `measure_blur`, also the edge's blur (only the last pass's is used).
EdgeFit fit_edge(const cv::Mat& gray, const CameraModel& cam, const cv::Point2d& a,
                 const cv::Point2d& b, const cv::Point2d& inside, double half_width_px,
                 const EdgeRefinerOptions& opt, bool measure_blur, bool strongest = false) {
  EdgeFit fit;
  const cv::Point2d ab = b - a;
  const double len = std::hypot(ab.x, ab.y);
  if (len < 4) return fit;
  const cv::Point2d dir = ab / len;
  const cv::Point2d nrm(-dir.y, dir.x);
  const double t0 = opt.corner_margin_fraction * len;
  const int profiles = std::max(2, static_cast<int>((len - 2 * t0) * opt.samples_per_px));
  // The profile extends past the search band so the centroid window and the blur window of an
  // edge found at the band limit still lie on samples.
  const int search_steps = static_cast<int>(std::ceil(half_width_px / kProfileStepPx));
  const int half_steps = search_steps + static_cast<int>(std::ceil(kWindowPx / kProfileStepPx)) + 1;
  const int steps = 2 * half_steps + 1;
  const int ink_reach_steps = static_cast<int>(std::lround(kInkReachPx / kProfileStepPx));

  // Each profile is a straight segment in ideal pixels. Only its two ends and its middle are
  // distorted; the samples between follow the parabola through those three raw points. Over a
  // profile (at most ~20 px) the lens bends the segment by far less than a thousandth of a
  // pixel beyond that parabola, and distorting every sample (cv::projectPoints per point) was a
  // fifth of the pipeline's time.
  std::vector<cv::Point2d> ideal;
  ideal.reserve(static_cast<size_t>(profiles) * 3);
  const double half_len = half_steps * kProfileStepPx;
  for (int p = 0; p < profiles; ++p) {
    const double t = t0 + (len - 2 * t0) * (p + 0.5) / profiles;
    const cv::Point2d base = a + dir * t;
    ideal.push_back(base - nrm * half_len);
    ideal.push_back(base);
    ideal.push_back(base + nrm * half_len);
  }
  std::vector<cv::Point2d> ends;
  ideal_to_raw(ideal, cam, ends);
  // The parabola's parameter at each step, the same for every profile.
  std::vector<double> us(steps), uus(steps);
  for (int k = -half_steps; k <= half_steps; ++k) {
    us[k + half_steps] = static_cast<double>(k) / half_steps;
    uus[k + half_steps] = us[k + half_steps] * us[k + half_steps];
  }

  // Derivative profiles (grey levels per px) across the edge, one row per profile.
  const int dsteps = steps - 2;
  std::vector<double> deriv(static_cast<size_t>(profiles) * dsteps, 0.0);
  std::vector<char> valid(profiles, 1);
  std::vector<double> values(steps);
  for (int p = 0; p < profiles; ++p) {
    const cv::Point2d lo = ends[3 * p], mid = ends[3 * p + 1], hi = ends[3 * p + 2];
    const cv::Point2d d1 = 0.5 * (hi - lo), d2 = 0.5 * (hi + lo) - mid;
    for (int k = 0; k < steps && valid[p]; ++k) {
      const cv::Point2d q = mid + us[k] * d1 + uus[k] * d2;
      if (!sample_bilinear<std::uint8_t>(gray, q.x, q.y, values[k])) valid[p] = 0;
    }
    if (!valid[p]) continue;
    for (int k = 0; k < dsteps; ++k)
      deriv[static_cast<size_t>(p) * dsteps + k] =
          (values[k + 2] - values[k]) / (2 * kProfileStepPx);
  }

  // A label is bright paper on darker cardboard (the detector's contrast test): across its
  // outline, grey rises toward the inside. Printing inside has far stronger edges of both
  // polarities (ink on paper), so neither the strongest peak nor the majority polarity can be
  // trusted: the outline is the OUTERMOST rising edge of substantial strength.
  const double inward = nrm.dot(inside - a) >= 0 ? 1.0 : -1.0;
  const double polarity = inward;

  std::vector<cv::Point2d> pts;
  std::vector<int> pts_profile;
  std::vector<double> pts_offset;
  for (int p = 0; p < profiles; ++p) {
    if (!valid[p]) continue;
    const double* g = &deriv[static_cast<size_t>(p) * dsteps];
    // Derivative sample k sits at profile offset (k + 1 - half_steps) steps.
    const int k_lo = half_steps - 1 - search_steps, k_hi = half_steps - 1 + search_steps;
    double gmax = 0;
    int kmax = -1;  // the strongest rising edge in the band
    for (int k = k_lo; k <= k_hi; ++k) {
      if (polarity * g[k] > gmax) {
        gmax = polarity * g[k];
        kmax = k;
      }
    }
    const double thr = std::max(opt.min_gradient, kOutlinePeakFraction * gmax);
    const double thr_inked = std::max(opt.min_gradient, kInkedOutlinePeakFraction * gmax);
    const int step_in = inward > 0 ? 1 : -1;
    auto ink_follows = [&](int k, double gk) {
      for (int j = 1; j <= ink_reach_steps; ++j) {
        const int kk = k + step_in * j;
        if (kk < 0 || kk >= dsteps) return false;
        if (polarity * g[kk] <= -gk) return true;
      }
      return false;
    };
    int kbest = strongest && gmax > opt.min_gradient ? kmax : -1;
    // From the outside in: k ascending when the inside lies along +nrm.
    for (int i = 0; i <= k_hi - k_lo && !strongest; ++i) {
      const int k = inward > 0 ? k_lo + i : k_hi - i;
      const double gk = polarity * g[k];
      if (gk < thr_inked) continue;
      const double prev = k > 0 ? polarity * g[k - 1] : -1e9;
      const double next = k + 1 < dsteps ? polarity * g[k + 1] : -1e9;
      if (gk >= prev && gk >= next && (gk >= thr || ink_follows(k, gk))) {
        kbest = k;
        break;
      }
    }
    if (kbest < 0) continue;
    // The centroid of the gradient around the peak, not the peak itself (edge_profile.hpp).
    const double centre =
        edge_centroid(g, dsteps, kbest, static_cast<int>(kCentroidPx / kProfileStepPx), polarity);
    const double offset = (centre + 1 - half_steps) * kProfileStepPx;
    const double t = t0 + (len - 2 * t0) * (p + 0.5) / profiles;
    pts.push_back(a + dir * t + nrm * offset);
    pts_profile.push_back(p);
    pts_offset.push_back(offset);
  }
  if (static_cast<int>(pts.size()) < opt.min_points_per_edge) return fit;
  {
    int prev = -1;
    for (const int p : pts_profile) {
      fit.longest_gap = std::max(fit.longest_gap, p - prev - 1);
      prev = p;
    }
    fit.longest_gap = std::max(fit.longest_gap, profiles - prev - 1);
  }

  // Robust refit: drop points far from the line, with a threshold from the residual spread.
  std::vector<char> keep(pts.size(), 1);
  Line line = fit_line(pts, keep);
  std::vector<double> res(pts.size());
  for (int iter = 0; iter < 4; ++iter) {
    std::vector<double> absres;
    absres.reserve(pts.size());
    for (size_t i = 0; i < pts.size(); ++i) {
      res[i] = line.normal.x * pts[i].x + line.normal.y * pts[i].y - line.d;
      absres.push_back(std::abs(res[i]));
    }
    std::nth_element(absres.begin(), absres.begin() + absres.size() / 2, absres.end());
    const double mad_sigma = 1.4826 * absres[absres.size() / 2];
    const double thr = std::min(opt.outlier_px, std::max(3.0 * mad_sigma, 0.05));
    int n = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
      keep[i] = std::abs(res[i]) <= thr;
      n += keep[i];
    }
    if (n < opt.min_points_per_edge) return fit;
    line = fit_line(pts, keep);
  }
  double ss = 0;
  int n = 0, on_line = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const double r = line.normal.x * pts[i].x + line.normal.y * pts[i].y - line.d;
    // Support: the edge within a fixed distance of the line, independent of how tight the
    // adaptive inlier threshold got on a clean edge.
    on_line += std::abs(r) <= opt.support_px ? 1 : 0;
    if (!keep[i]) continue;
    ss += r * r;
    ++n;
  }
  fit.ok = true;
  fit.line = line;
  fit.inliers = n;
  fit.on_line = on_line;
  fit.profiles = profiles;
  fit.rms_px = std::sqrt(ss / n);
  if (!measure_blur) return fit;

  // Mean derivative profile aligned on the fitted line; its second moment is the edge blur.
  // Offsets are measured along the profile normal, which is the line normal to first order.
  const int half_bins = static_cast<int>(kWindowPx / kProfileStepPx);
  std::vector<double> mean(2 * half_bins + 1, 0.0);
  std::vector<int> count(2 * half_bins + 1, 0);
  const double sign_nrm = (line.normal.x * nrm.x + line.normal.y * nrm.y) >= 0 ? 1.0 : -1.0;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!keep[i]) continue;
    const int p = pts_profile[i];
    const double* g = &deriv[static_cast<size_t>(p) * dsteps];
    // Where the fitted line crosses this profile, in derivative-sample units.
    const double line_offset = pts_offset[i] - sign_nrm * res[i];
    const double centre_k = line_offset / kProfileStepPx + half_steps - 1;
    for (int j = -half_bins; j <= half_bins; ++j) {
      const double kf = centre_k + j;
      const int k0 = static_cast<int>(std::floor(kf));
      if (k0 < 0 || k0 + 1 >= dsteps) continue;
      const double f = kf - k0;
      mean[j + half_bins] += polarity * ((1 - f) * g[k0] + f * g[k0 + 1]);
      ++count[j + half_bins];
    }
  }
  // Blur from the step height over the peak slope of the mean profile: for a Gaussian-blurred
  // step, sigma = step / (sqrt(2 pi) * peak). Unlike the second moment, this does not depend on
  // the profile tails that the window truncates. The step is twice the outer half of the profile's
  // integral, from the window's outer end to the peak: print inside the outline (a frame line, text
  // along the margin) falls and rises again within the window's inner half, and in the whole
  // integral made the step, and the blur, too small: a frame line 2-4 px inside took a 0.66 px
  // blur down to 0-0.52 px (0.69-0.72 px from the outer half). The photometric refiner matches
  // the two cameras' blur from these; bench seeds 1-9: paper normal mean 1.23-1.64 -> 1.14-1.46
  // degrees.
  bool complete = true;
  for (int j = -half_bins; j <= half_bins; ++j) {
    if (count[j + half_bins] == 0) complete = false;
  }
  if (complete) {
    std::vector<double> g(mean.size());
    for (size_t j = 0; j < mean.size(); ++j) g[j] = mean[j] / count[j];
    size_t jmax = 1;
    for (size_t j = 1; j + 1 < g.size(); ++j)
      if (g[j] > g[jmax]) jmax = j;
    const double gm = g[jmax - 1], g0 = g[jmax], gp = g[jmax + 1];
    const double denom = gm - 2 * g0 + gp;
    const double peak = denom < 0 ? g0 - 0.125 * (gm - gp) * (gm - gp) / denom : g0;
    // The parabola's vertex, in bins from jmax toward +nrm; the inside lies along +nrm when
    // inward > 0.
    const double vertex = denom < 0 ? (gm - gp) / (2 * denom) : 0.0;
    double outer_half = 0.5 * g0 + inward * vertex * g0;
    if (inward > 0) {
      for (size_t j = 0; j < jmax; ++j) outer_half += g[j];
    } else {
      for (size_t j = jmax + 1; j < g.size(); ++j) outer_half += g[j];
    }
    const double step = 2 * outer_half * kProfileStepPx;
    if (step > 0 && peak > 0) fit.blur_px = step / (std::sqrt(2 * CV_PI) * peak);
  }
  return fit;
}

// A label stuck close to one edge of its box, the box on a darker floor: across that side the grey
// rises twice, floor to cardboard at the box's edge and cardboard to paper at the label's, a few
// pixels further in. Where the start lies at the box's edge (the detector's region took in the
// cardboard strip), the outermost rising edge is the box's, and the side comes out whole on it:
// bench seed 1, scene 1, label 5, 14 mm too wide and 4.5 mm off. The mean grey across the side
// tells the two apart: outside the box's edge lies floor, darker than the cardboard outside the
// other three sides, and between the two rises lies cardboard at that level, with no fall (print
// or a frame line inside a label falls first). Sampled on kBoxEdgeProfiles lines across the
// side, every kBoxEdgeStepPx from kBoxEdgeOuterPx outside to the reach past it, each line bent
// through the three distorted points as fit_edge does.
constexpr int kBoxEdgeProfiles = 16;
constexpr double kBoxEdgeStepPx = 0.5;
constexpr double kBoxEdgeOuterPx = -3.0;
// Where the outside level is read (px, outward), and the half-width of a rise (px): the blur of
// both cameras (0.6-0.8 px) and the pixel spread an edge over about 2 px.
constexpr double kBoxEdgeOutsidePx = -2.0;
constexpr double kBoxEdgeRiseHalfPx = 1.5;
// The label's edge at least this far inside the box's (px): closer, the two rises merge.
constexpr double kBoxEdgeMinGapPx = 2.5;
// The second rise: at least this many grey levels and this share of the first. A narrow paper
// margin before print, blurred, reaches a fraction of the paper's level: 24 against the box's 64
// grey levels on the scene above.
constexpr double kBoxEdgeMinRiseGrey = 12;
constexpr double kBoxEdgeMinRiseShare = 0.3;
// Between the rises the mean may fall this much at most (grey levels): its noise over 16 lines is
// about 0.6 (sigma 2.5), a frame line or print falls by tens.
constexpr double kBoxEdgeMaxFallGrey = 3;
// Outside the side the floor, at least this much darker than the cardboard outside the other
// sides (their median); between the rises cardboard, within this much of it (grey levels).
constexpr double kBoxEdgeFloorDarkerGrey = 15;
constexpr double kBoxEdgeCardboardGrey = 10;

// A side a->b (ideal pixels) on its fitted line: its length and direction, the normal toward
// `inside`, and the foot of a on the line. False when too short for the box-edge test.
struct SideFrame {
  double len = 0;
  cv::Point2d dir, in, a_on;
};
bool side_frame(const Line& line, const cv::Point2d& a, const cv::Point2d& b,
                const cv::Point2d& inside, SideFrame& f) {
  const cv::Point2d ab = b - a;
  f.len = std::hypot(ab.x, ab.y);
  if (f.len < 8) return false;
  f.dir = ab / f.len;
  f.in = line.normal;
  if (f.in.dot(inside - a) < 0) f.in = -f.in;
  f.a_on = a - line.normal * (line.normal.dot(a) - line.d);
  return true;
}

// n samples along the parabola through three raw points lo, mid, hi (as fit_edge bends its
// profiles), each times `weight` added to sums[j]; false where one leaves the image.
bool add_bent_line(const cv::Mat& gray, const cv::Point2d& lo, const cv::Point2d& mid,
                   const cv::Point2d& hi, int n, double weight, double* sums) {
  const cv::Point2d d1 = 0.5 * (hi - lo), d2 = 0.5 * (hi + lo) - mid;
  for (int j = 0; j < n; ++j) {
    const double u = -1.0 + 2.0 * j / (n - 1);
    const cv::Point2d q = mid + u * d1 + u * u * d2;
    double v = 0;
    if (!sample_bilinear<std::uint8_t>(gray, q.x, q.y, v)) return false;
    sums[j] += v * weight;
  }
  return true;
}

// The mean grey along side a->b (ideal pixels), kBoxEdgeOutsidePx outside its fitted line, on the
// kBoxEdgeProfiles lines mean_grey_across() samples (one parabola through three distorted points
// along the side: the level, not an edge, is read); -1 where it leaves the image.
double outside_grey(const cv::Mat& gray, const CameraModel& cam, const Line& line,
                    const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& inside) {
  SideFrame f;
  if (!side_frame(line, a, b, inside, f)) return -1;
  const cv::Point2d a_out = f.a_on + f.in * kBoxEdgeOutsidePx;
  const double t_lo = f.len * (0.15 + 0.35 / kBoxEdgeProfiles),
               t_hi = f.len * (0.85 - 0.35 / kBoxEdgeProfiles);
  const std::vector<cv::Point2d> ideal = {
      a_out + f.dir * t_lo, a_out + f.dir * (0.5 * (t_lo + t_hi)), a_out + f.dir * t_hi};
  std::vector<cv::Point2d> ends;
  ideal_to_raw(ideal, cam, ends);
  std::array<double, kBoxEdgeProfiles> values{};
  if (!add_bent_line(gray, ends[0], ends[1], ends[2], kBoxEdgeProfiles, 1.0, values.data()))
    return -1;
  double sum = 0;
  for (const double v : values) sum += v;
  return sum / kBoxEdgeProfiles;
}

// The mean grey across side a->b (ideal pixels) along its fitted line, from kBoxEdgeOuterPx
// outside to far_px inside; empty where the lines leave the image.
std::vector<double> mean_grey_across(const cv::Mat& gray, const CameraModel& cam, const Line& line,
                                     const cv::Point2d& a, const cv::Point2d& b,
                                     const cv::Point2d& inside, double far_px) {
  SideFrame f;
  if (!side_frame(line, a, b, inside, f)) return {};
  const int n = static_cast<int>(std::lround((far_px - kBoxEdgeOuterPx) / kBoxEdgeStepPx)) + 1;
  const double far = kBoxEdgeOuterPx + (n - 1) * kBoxEdgeStepPx;
  std::vector<cv::Point2d> ideal;
  ideal.reserve(3 * kBoxEdgeProfiles);
  for (int i = 0; i < kBoxEdgeProfiles; ++i) {
    // The middle 0.7 of the side: clear of the corners' rounding and of a cut corner's chamfer.
    const cv::Point2d base = f.a_on + f.dir * (f.len * (0.15 + 0.7 * (i + 0.5) / kBoxEdgeProfiles));
    ideal.push_back(base + f.in * kBoxEdgeOuterPx);
    ideal.push_back(base + f.in * (0.5 * (kBoxEdgeOuterPx + far)));
    ideal.push_back(base + f.in * far);
  }
  std::vector<cv::Point2d> ends;
  ideal_to_raw(ideal, cam, ends);
  std::vector<double> mean(n, 0.0);
  for (int i = 0; i < kBoxEdgeProfiles; ++i)
    if (!add_bent_line(gray, ends[3 * i], ends[3 * i + 1], ends[3 * i + 2], n,
                       1.0 / kBoxEdgeProfiles, mean.data()))
      return {};
  return mean;
}

// Where a mean profile from mean_grey_across() rises a second time, with no fall before it, as at
// a box's edge just outside a label, at most reach_px in: the offset (px, inward) of that rise,
// and the grey level between the two rises. Offset 0 when there is none.
struct SecondRise {
  double offset_px = 0;
  double between = 0;
};
SecondRise second_rise(const std::vector<double>& mean, double reach_px) {
  SecondRise r;
  if (mean.size() < 2) return r;
  auto at = [&mean](double o) {
    const double jf = (o - kBoxEdgeOuterPx) / kBoxEdgeStepPx;
    const int j0 =
        std::clamp(static_cast<int>(std::floor(jf)), 0, static_cast<int>(mean.size()) - 2);
    const double f = std::clamp(jf - j0, 0.0, 1.0);
    return (1 - f) * mean[j0] + f * mean[j0 + 1];
  };
  const double first = at(kBoxEdgeRiseHalfPx) - at(-kBoxEdgeRiseHalfPx);
  if (first <= 0) return r;
  double best = 0, best_slope = 0;
  for (double o = kBoxEdgeMinGapPx; o <= reach_px + 1e-9; o += kBoxEdgeStepPx) {
    const double slope = at(o + 0.5 * kBoxEdgeStepPx) - at(o - 0.5 * kBoxEdgeStepPx);
    if (slope > best_slope) {
      best_slope = slope;
      best = o;
    }
  }
  if (best == 0) return r;
  const double rise = at(best + kBoxEdgeRiseHalfPx) - at(best - kBoxEdgeRiseHalfPx);
  if (rise < std::max(kBoxEdgeMinRiseGrey, kBoxEdgeMinRiseShare * first)) return r;
  double highest = at(1.0), sum = 0;
  int count = 0;
  for (double o = 1.0; o <= best - 1.0 + 1e-9; o += kBoxEdgeStepPx) {
    const double v = at(o);
    highest = std::max(highest, v);
    if (v < highest - kBoxEdgeMaxFallGrey) return r;
    if (o >= kBoxEdgeRiseHalfPx && o <= best - kBoxEdgeRiseHalfPx + 1e-9) {
      sum += v;
      ++count;
    }
  }
  r.between = count > 0 ? sum / count : at(0.5 * (1.0 + best));
  r.offset_px = best;
  return r;
}

// The sides fitted on a box's edge (second_rise(), outside darker than the other sides' outside
// by kBoxEdgeFloorDarkerGrey, cardboard between) moved onto the label's edge further in. True
// when one moved.
bool move_sides_off_box_edges(const cv::Mat& gray, const CameraModel& cam,
                              const std::array<cv::Point2d, 4>& corners,
                              std::array<EdgeFit, 4>& fits, double reach_px) {
  const cv::Point2d centre = 0.25 * (corners[0] + corners[1] + corners[2] + corners[3]);
  // The outside levels first: the profile across a side is read only where floor lies outside
  // it (the test's cost, a sixth of the edge refiner's when read for every side).
  std::array<double, 4> outside{};
  for (int i = 0; i < 4; ++i) {
    outside[i] = outside_grey(gray, cam, fits[i].line, corners[i], corners[(i + 1) % 4], centre);
    if (outside[i] < 0) return false;
  }
  bool moved = false;
  for (int i = 0; i < 4; ++i) {
    std::array<double, 3> others{};
    for (int j = 1; j < 4; ++j) others[j - 1] = outside[(i + j) % 4];
    std::sort(others.begin(), others.end());
    const double cardboard = others[1];
    if (outside[i] > cardboard - kBoxEdgeFloorDarkerGrey) continue;
    const SecondRise rise =
        second_rise(mean_grey_across(gray, cam, fits[i].line, corners[i], corners[(i + 1) % 4],
                                     centre, reach_px + 2 * kBoxEdgeRiseHalfPx),
                    reach_px);
    if (rise.offset_px <= 0 || std::abs(rise.between - cardboard) > kBoxEdgeCardboardGrey) continue;
    const double sign = fits[i].line.normal.dot(centre - corners[i]) >= 0 ? 1.0 : -1.0;
    fits[i].line.d += sign * rise.offset_px;
    moved = true;
  }
  return moved;
}

}  // namespace

QuadRefinement refine_quad_edges(const cv::Mat& gray, const std::array<cv::Point2d, 4>& corners_px,
                                 const cv::Matx33d& camera_matrix, const cv::Mat& dist,
                                 const EdgeRefinerOptions& options) {
  QuadRefinement out;
  out.corners_px = corners_px;
  if (const Status s = options.validate(); !s) {
    out.message = s.error();
    return out;
  }
  if (gray.empty() || gray.type() != CV_8UC1) {
    out.message = "edge refiner: image must be non-empty CV_8UC1";
    return out;
  }
  CameraModel cam{camera_matrix, camera_matrix.inv(), dist, std::nullopt};
  if (auto lens = LensDistortion::from(dist, "dist")) cam.lens = *lens;

  std::vector<cv::Point2d> raw_in(corners_px.begin(), corners_px.end()), norm_in;
  cv::undistortPoints(raw_in, norm_in, camera_matrix, dist);
  std::array<cv::Point2d, 4> ideal{};
  for (int i = 0; i < 4; ++i) {
    const cv::Vec3d q = camera_matrix * cv::Vec3d(norm_in[i].x, norm_in[i].y, 1.0);
    ideal[i] = cv::Point2d(q[0] / q[2], q[1] / q[2]);
  }

  // Three passes: the first searches the whole band (a corner found at reduced resolution next to
  // dark print can be several pixels off, which tilts the approximate side), the next ones
  // re-sample perpendicular to the fitted lines in narrower bands so the profiles cross the edge
  // squarely and print next to the outline drops out.
  std::array<EdgeFit, 4> fits{};
  const double half_widths[3] = {options.search_px,
                                 std::min(options.search_px, std::max(1.5, options.search_px / 2)),
                                 std::min(options.search_px, 1.5)};
  // The corners where the fitted sides meet; false (and the message) where two are parallel.
  auto meet = [&fits, &ideal, &out]() {
    std::array<cv::Point2d, 4> next{};
    for (int i = 0; i < 4; ++i) {
      if (!intersect(fits[(i + 3) % 4].line, fits[i].line, next[i])) {
        out.message =
            "edge refiner: sides meeting at corner " + std::to_string(i) + " are parallel";
        return false;
      }
    }
    ideal = next;
    return true;
  };
  // One pass: every side fitted in a band `half` wide about the current outline, then its corners.
  // `retry`: a side short of kWeakSideSupport is fitted again on each profile's strongest edge.
  auto fit_sides = [&](double half, bool last, bool retry) {
    const cv::Point2d centre = 0.25 * (ideal[0] + ideal[1] + ideal[2] + ideal[3]);
    for (int i = 0; i < 4; ++i) {
      fits[i] = fit_edge(gray, cam, ideal[i], ideal[(i + 1) % 4], centre, half, options, last);
      // A corner found at reduced resolution a few pixels off can put the box's own edge, just
      // outside the label and weaker, into part of the first band: the outermost edges then mix
      // the two and the side comes out tilted and weak. Each profile's strongest rising edge is
      // the label's there; the fit with more of the side on its line is kept.
      if (retry && (!fits[i].ok || fits[i].on_line < kWeakSideSupport * fits[i].profiles)) {
        const EdgeFit strong =
            fit_edge(gray, cam, ideal[i], ideal[(i + 1) % 4], centre, half, options, last, true);
        if (strong.ok && (!fits[i].ok || strong.on_line > fits[i].on_line)) fits[i] = strong;
      }
      if (!fits[i].ok) {
        out.message = "edge refiner: too few edge points on side " + std::to_string(i);
        return false;
      }
    }
    return meet();
  };
  for (int pass = 0; pass < 3; ++pass)
    if (!fit_sides(half_widths[pass], pass == 2, half_widths[pass] == half_widths[0])) return out;
  // A side fitted on its box's edge, just outside the label, is moved onto the label's edge and
  // the outline fitted again from there, twice in the last pass's band, which keeps the box's
  // edge (kBoxEdgeMinGapPx out at least) outside, and without the retry on the strongest edges
  // (the box's is as strong as the label's). With the retry, found-again outlines (a 1.5 px band
  // from the first pass on) gave bench seed 2, scene 6, a label partly hidden, 10.7 mm off.
  if (move_sides_off_box_edges(gray, cam, ideal, fits, options.max_corner_shift_px)) {
    if (!meet()) return out;
    for (int pass = 0; pass < 2; ++pass)
      if (!fit_sides(half_widths[2], pass == 1, false)) return out;
  }

  std::vector<cv::Point2d> ideal_v(ideal.begin(), ideal.end()), raw_out;
  ideal_to_raw(ideal_v, cam, raw_out);
  double blur_sum = 0;
  int blur_n = 0;
  for (int i = 0; i < 4; ++i) {
    const double shift = std::hypot(raw_out[i].x - corners_px[i].x, raw_out[i].y - corners_px[i].y);
    if (!(shift <= options.max_corner_shift_px)) {
      out.message = "edge refiner: corner " + std::to_string(i) + " moved " +
                    std::to_string(shift) + " px (more than edge_refiner.max_corner_shift_px)";
      return out;
    }
    out.edge_rms_px[i] = fits[i].rms_px;
    out.edge_points += fits[i].inliers;
    out.edge_support[i] =
        fits[i].profiles > 0 ? static_cast<double>(fits[i].on_line) / fits[i].profiles : 0.0;
    out.edge_gap[i] =
        fits[i].profiles > 0 ? static_cast<double>(fits[i].longest_gap) / fits[i].profiles : 1.0;
    if (fits[i].blur_px > 0) {
      blur_sum += fits[i].blur_px;
      ++blur_n;
    }
  }
  for (int i = 0; i < 4; ++i) {
    out.corners_px[i] = raw_out[i];
    const cv::Vec3d r = cam.K_inv * cv::Vec3d(ideal[i].x, ideal[i].y, 1.0);
    out.corners_normalised[i] = cv::Point2d(r[0] / r[2], r[1] / r[2]);
  }
  out.edge_blur_px = blur_n > 0 ? blur_sum / blur_n : 0.0;
  out.ok = true;
  out.message = "ok";
  return out;
}

}  // namespace labelpose
