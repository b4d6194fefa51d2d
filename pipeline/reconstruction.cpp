// SPDX-License-Identifier: Apache-2.0
// Triangulation, plane fitting and the label pose.
#include "pipeline/reconstruction.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <random>

namespace labelpose {

bool triangulate_midpoint(const StereoCalibration& calib, const cv::Point2d& l,
                          const cv::Point2d& r, cv::Vec3d& X) {
  // Left ray: λ d1 from the origin. Right ray in the left frame: c2 + μ d2.
  const cv::Vec3d d1(l.x, l.y, 1);
  const cv::Vec3d c2 = calib.right_centre_in_left();
  const cv::Vec3d d2 = calib.R.t() * cv::Vec3d(r.x, r.y, 1);
  const double a = d1.dot(d1), b = d1.dot(d2), c = d2.dot(d2);
  const double d = d1.dot(c2), e = d2.dot(c2);
  const double den = a * c - b * b;
  if (std::abs(den) < 1e-12) return false;
  const double lambda = (d * c - b * e) / den;
  const double mu = (b * d - a * e) / den;
  if (lambda <= 0 || mu <= 0) return false;
  X = 0.5 * (lambda * d1 + (c2 + mu * d2));
  return true;
}

double depth_sigma_mm(const StereoCalibration& calib, double z_mm, double sigma_px) {
  const double f = 0.5 * (calib.M1(0, 0) + calib.M1(1, 1));
  return z_mm * z_mm / (f * calib.baseline_mm()) * sigma_px;
}

namespace {

void orient_toward_camera(Plane& p) {
  // At the camera centre the signed distance is offset; the camera is on the positive side when
  // normal . X < 0 on the plane, i.e. offset > 0.
  if (p.offset_mm < 0) {
    p.normal = -p.normal;
    p.offset_mm = -p.offset_mm;
  }
}

}  // namespace

PlaneFit fit_plane_lsq(const std::vector<cv::Vec3d>& pts, const std::vector<double>& w) {
  PlaneFit fit;
  fit.points = static_cast<int>(pts.size());
  if (pts.size() < 3) return fit;
  double sw = 0;
  cv::Vec3d c(0, 0, 0);
  for (size_t i = 0; i < pts.size(); ++i) {
    const double wi = w.empty() ? 1.0 : w[i];
    c += wi * pts[i];
    sw += wi;
  }
  if (sw <= 0) return fit;
  c *= 1.0 / sw;
  cv::Matx33d S = cv::Matx33d::zeros();
  for (size_t i = 0; i < pts.size(); ++i) {
    const double wi = w.empty() ? 1.0 : w[i];
    const cv::Vec3d d = pts[i] - c;
    S += wi * (d * d.t());
  }
  cv::Matx31d evals;
  cv::Matx33d evecs;
  cv::eigen(S, evals, evecs);  // descending eigenvalues, rows are eigenvectors
  fit.plane.normal = cv::Vec3d(evecs(2, 0), evecs(2, 1), evecs(2, 2));
  fit.plane.offset_mm = -fit.plane.normal.dot(c);
  orient_toward_camera(fit.plane);
  double ss = 0;
  for (const auto& p : pts) ss += fit.plane.distance(p) * fit.plane.distance(p);
  fit.rms_mm = std::sqrt(ss / static_cast<double>(pts.size()));
  fit.inliers = fit.points;
  fit.ok = std::isfinite(fit.plane.offset_mm);
  return fit;
}

PlaneFit fit_plane_robust(const std::vector<cv::Vec3d>& pts, double threshold_mm, int iterations) {
  PlaneFit best;
  best.points = static_cast<int>(pts.size());
  if (pts.size() < 3) return best;
  std::mt19937 rng(12345);
  std::uniform_int_distribution<size_t> pick(0, pts.size() - 1);
  size_t best_count = 0;
  double best_cost = 1e300;
  Plane best_plane;
  for (int it = 0; it < iterations; ++it) {
    const size_t a = pick(rng), b = pick(rng), c = pick(rng);
    if (a == b || b == c || a == c) continue;
    cv::Vec3d n = (pts[b] - pts[a]).cross(pts[c] - pts[a]);
    const double nn = cv::norm(n);
    if (nn < 1e-9) continue;
    Plane p;
    p.normal = n * (1.0 / nn);
    p.offset_mm = -p.normal.dot(pts[a]);
    size_t count = 0;
    double cost = 0;  // MSAC: truncated squared residual
    for (const auto& x : pts) {
      const double d = p.distance(x);
      if (std::abs(d) < threshold_mm) {
        ++count;
        cost += d * d;
      } else {
        cost += threshold_mm * threshold_mm;
      }
    }
    if (cost < best_cost) {
      best_cost = cost;
      best_count = count;
      best_plane = p;
    }
  }
  if (best_count < 3) {
    // Degenerate sample set: fall back to least squares on everything.
    return fit_plane_lsq(pts, {});
  }
  std::vector<cv::Vec3d> inl;
  for (int pass = 0; pass < 2; ++pass) {
    inl.clear();
    for (const auto& x : pts) {
      if (std::abs(best_plane.distance(x)) < threshold_mm) inl.push_back(x);
    }
    if (inl.size() < 3) break;
    const PlaneFit f = fit_plane_lsq(inl, {});
    if (!f.ok) break;
    best_plane = f.plane;
  }
  PlaneFit out = fit_plane_lsq(inl.size() >= 3 ? inl : pts, {});
  out.points = static_cast<int>(pts.size());
  return out;
}

bool ray_plane(const Plane& plane, const cv::Point2d& n, cv::Vec3d& X) {
  const cv::Vec3d d(n.x, n.y, 1);
  const double den = plane.normal.dot(d);
  if (std::abs(den) < 1e-9) return false;
  const double t = -plane.offset_mm / den;
  if (t <= 0) return false;
  X = t * d;
  return true;
}

bool transfer_through_plane(const StereoCalibration& c, const Plane& plane,
                            const std::vector<cv::Point2d>& normalised, bool left_to_right,
                            std::vector<cv::Point2d>& out_px) {
  const cv::Matx33d Rt = c.R.t();
  // The plane in the frame of the camera the rays start from: n . X + offset = 0.
  const cv::Vec3d n = left_to_right ? plane.normal : cv::Vec3d(c.R * plane.normal);
  const double offset = left_to_right ? plane.offset_mm : plane.offset_mm - n.dot(c.T);
  std::vector<cv::Point3d> pts;
  pts.reserve(normalised.size());
  for (const auto& p : normalised) {
    const cv::Vec3d r(p.x, p.y, 1.0);
    const double den = n.dot(r);
    if (std::abs(den) < 1e-9) return false;
    const double t = -offset / den;
    if (!(t > 0)) return false;
    // Into the other camera's frame: X_right = R X_left + T.
    const cv::Vec3d X =
        left_to_right ? cv::Vec3d(c.R * (r * t) + c.T) : cv::Vec3d(Rt * (r * t - c.T));
    pts.emplace_back(X[0], X[1], X[2]);
  }
  out_px.clear();
  if (pts.empty()) return true;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), left_to_right ? c.M2 : c.M1,
                    left_to_right ? c.D2 : c.D1, out_px);
  return true;
}

bool pose_from_plane(const Plane& plane, const std::array<cv::Point2d, 4>& left_normalised,
                     LabelPose& pose, std::array<int, 4>& order) {
  std::array<cv::Vec3d, 4> P{};
  for (int i = 0; i < 4; ++i) {
    if (!ray_plane(plane, left_normalised[i], P[i])) return false;
  }
  cv::Vec3d c(0, 0, 0);
  for (const auto& p : P) c += 0.25 * p;
  // Opposite sides averaged (directions made consistent): a = along 0→1 / 3→2, b = along 1→2 / 0→3.
  const cv::Vec3d a = 0.5 * ((P[1] - P[0]) + (P[2] - P[3]));
  const cv::Vec3d b = 0.5 * ((P[2] - P[1]) + (P[3] - P[0]));
  const bool a_long = cv::norm(a) >= cv::norm(b);
  const cv::Vec3d z = plane.normal;
  cv::Vec3d x = a_long ? a : b;
  x -= z * z.dot(x);  // into the plane
  x *= 1.0 / cv::norm(x);
  cv::Vec3d y = z.cross(x);
  // Sides along x and y measured on the plane.
  std::array<double, 4> u{}, v{};
  for (int i = 0; i < 4; ++i) {
    u[i] = (P[i] - c).dot(x);
    v[i] = (P[i] - c).dot(y);
  }
  // Reorder: output corner k at signs (-,-), (+,-), (+,+), (-,+).
  const std::array<std::pair<int, int>, 4> signs{{{-1, -1}, {1, -1}, {1, 1}, {-1, 1}}};
  std::array<bool, 4> used{};
  for (int k = 0; k < 4; ++k) {
    double best = -1e300;
    int bi = 0;
    for (int i = 0; i < 4; ++i) {
      if (used[i]) continue;
      const double s = signs[k].first * u[i] + signs[k].second * v[i];
      if (s > best) {
        best = s;
        bi = i;
      }
    }
    used[bi] = true;
    order[k] = bi;
  }
  pose.centroid_mm = c;
  pose.x_axis = x;
  pose.y_axis = y;
  pose.z_axis = z;
  for (int k = 0; k < 4; ++k) pose.corners_mm[k] = P[order[k]];
  const auto& Q = pose.corners_mm;
  pose.long_side_mm = 0.5 * (cv::norm(Q[1] - Q[0]) + cv::norm(Q[2] - Q[3]));
  pose.short_side_mm = 0.5 * (cv::norm(Q[3] - Q[0]) + cv::norm(Q[2] - Q[1]));
  return true;
}

}  // namespace labelpose
