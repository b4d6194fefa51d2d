// SPDX-License-Identifier: Apache-2.0
// The warm-up pair: four rays cast per pixel of the boxes' region through each camera's lens model.
// (The test scene renderer does far more; this is the least that gives every stage work, and the
// pipeline may not use test code.)
#include "pipeline/warm_up.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "pipeline/lens_distortion.hpp"

namespace labelpose {
namespace {

constexpr double kDisparityPx = 48;       // sets the distance: f * baseline / this
constexpr double kWidthShare = 1.0 / 10;  // a label's long side, as a share of the image width
constexpr double kBoxHalf = 0.8;          // a box's half side, in label lengths
constexpr double kBoxSpacing = 2.4;       // between box centres, in label lengths (no overlap)
constexpr double kFloorGrey = 45, kBoxGrey = 120, kPaperGrey = 215, kInkGrey = 40;

// A fixed pseudo-random value in [0, 1) per integer cell: the print's bars and glyphs.
double cell_hash(int a, int b) {
  std::uint32_t h =
      static_cast<std::uint32_t>(a) * 73856093u ^ static_cast<std::uint32_t>(b) * 19349663u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return (h & 0xffffu) / 65536.0;
}

// Grey level at label coordinates (u, v) mm from the label centre; L x S label, box around it.
double albedo(double u, double v, double L, double S) {
  if (std::abs(u) > kBoxHalf * L || std::abs(v) > kBoxHalf * L) return kFloorGrey;
  if (std::abs(u) > L / 2 || std::abs(v) > S / 2) return kBoxGrey;
  // Print inside an 8 % margin: a barcode on the left third, lines of glyphs on the rest.
  const double x = (u + L / 2) / L, y = (v + S / 2) / S;
  if (x < 0.08 || x > 0.92 || y < 0.1 || y > 0.9) return kPaperGrey;
  if (x < 0.38) {
    const int bar = static_cast<int>(x * 140);
    return cell_hash(bar, 7) < 0.5 ? kInkGrey : kPaperGrey;
  }
  const int row = static_cast<int>(y * 16), col = static_cast<int>(x * 60);
  if (row % 2 == 1) return kPaperGrey;
  return cell_hash(col, row) < 0.55 ? kInkGrey : kPaperGrey;
}

// One labelled box: its label's centre and in-plane axes (left camera frame, mm).
struct Box {
  cv::Vec3d centre, ax, ay;
};

// A box as one camera sees it: its top's normal and the plane's offset from the camera centre.
struct BoxInView {
  const Box* box;
  cv::Vec3d normal;
  double offset;  // normal . (centre - camera centre)
};

// The grey level seen along the ray origin + t * d: the nearest of `boxes` it meets, else the
// floor.
double shade(const std::vector<const BoxInView*>& boxes, const cv::Vec3d& origin,
             const cv::Vec3d& d, double L, double S) {
  double best_t = 1e300, grey = kFloorGrey;
  for (const BoxInView* b : boxes) {
    const double den = b->normal.dot(d);
    if (std::abs(den) < 1e-12) continue;
    const double t = b->offset / den;
    if (t <= 0 || t >= best_t) continue;
    const cv::Vec3d rel = origin + t * d - b->box->centre;
    const double u = b->box->ax.dot(rel), v = b->box->ay.dot(rel);
    if (std::abs(u) > kBoxHalf * L || std::abs(v) > kBoxHalf * L) continue;
    best_t = t;
    grey = albedo(u, v, L, S);
  }
  return grey;
}

cv::Mat render(const StereoCalibration& c, bool right, const std::vector<Box>& boxes, double L,
               double S) {
  const cv::Size size(c.image_width, c.image_height);
  const cv::Matx33d& M = right ? c.M2 : c.M1;
  const cv::Mat& D = right ? c.D2 : c.D1;
  // The camera in the left frame: x_cam = R_c * x_left + T_c.
  const cv::Matx33d Rc = right ? c.R : cv::Matx33d::eye();
  const cv::Vec3d Tc = right ? c.T : cv::Vec3d(0, 0, 0);
  const cv::Matx33d Rt = Rc.t();
  const cv::Vec3d origin = -(Rt * Tc);
  std::vector<BoxInView> views;
  for (const Box& b : boxes) {
    const cv::Vec3d n = b.ax.cross(b.ay);
    views.push_back({&b, n, n.dot(b.centre - origin)});
  }

  // The boxes' outlines in this image bound the pixels to cast.
  std::vector<cv::Point3d> outline;
  for (const Box& b : boxes)
    for (const double su : {-1.0, 1.0})
      for (const double sv : {-1.0, 1.0})
        outline.emplace_back(cv::Point3d(b.centre + kBoxHalf * L * (su * b.ax + sv * b.ay)));
  std::vector<cv::Point2d> img;
  cv::Mat rvec;
  cv::Rodrigues(cv::Mat(Rc), rvec);
  cv::projectPoints(outline, rvec, cv::Mat(Tc), cv::Mat(M), D, img);
  // Each box's bounds in this image (a pixel is cast only against the boxes it may show), and
  // all of them.
  std::vector<cv::Rect2d> box_bounds;
  cv::Rect2d bound;
  for (size_t i = 0; i < boxes.size(); ++i) {
    cv::Rect2d b;
    for (size_t k = 0; k < 4; ++k) b |= cv::Rect2d(img[4 * i + k], cv::Size2d(1, 1));
    bound |= b;
    box_bounds.emplace_back(b.x - 2, b.y - 2, b.width + 4, b.height + 4);
  }
  const cv::Rect roi =
      cv::Rect(cv::Point(static_cast<int>(bound.x) - 8, static_cast<int>(bound.y) - 8),
               cv::Point(static_cast<int>(bound.br().x) + 9, static_cast<int>(bound.br().y) + 9)) &
      cv::Rect(cv::Point(0, 0), size);

  cv::Mat out(size, CV_32F, cv::Scalar(kFloorGrey));
  if (roi.area() > 0) {
    // Rays through a grid of every kGridPx-th pixel over the region, interpolated between: the
    // lens bends them far too little over a few pixels to matter for this picture, and
    // undistorting every sample was most of the rendering time.
    constexpr int kGridPx = 4;
    const int gw = roi.width / kGridPx + 2, gh = roi.height / kGridPx + 2;
    std::vector<cv::Point2d> nodes, nrm;
    nodes.reserve(static_cast<size_t>(gw) * gh);
    for (int j = 0; j < gh; ++j)
      for (int i = 0; i < gw; ++i) nodes.emplace_back(roi.x + kGridPx * i, roi.y + kGridPx * j);
    undistort_points_precise(nodes, M, D, nrm);
    auto ray = [&](double x, double y) {
      const double gx = (x - roi.x) / kGridPx, gy = (y - roi.y) / kGridPx;
      const int i = std::clamp(static_cast<int>(std::floor(gx)), 0, gw - 2);
      const int j = std::clamp(static_cast<int>(std::floor(gy)), 0, gh - 2);
      const double fx = gx - i, fy = gy - j;
      const cv::Point2d* r0 = &nrm[static_cast<size_t>(j) * gw + i];
      const cv::Point2d* r1 = r0 + gw;
      return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
    };
    // Four samples a pixel, at +-1/4 px. Edges point-sampled once a pixel are staircases,
    // different in each camera, that the occlusion check takes for disagreement (a box turned
    // 5 degrees failed it so).
    std::vector<const BoxInView*> here;
    for (int y = roi.y; y < roi.br().y; ++y) {
      for (int x = roi.x; x < roi.br().x; ++x) {
        here.clear();
        for (size_t i = 0; i < boxes.size(); ++i)
          if (box_bounds[i].contains(cv::Point2d(x, y))) here.push_back(&views[i]);
        if (here.empty()) continue;
        double sum = 0;
        for (const double sy : {-0.25, 0.25}) {
          for (const double sx : {-0.25, 0.25}) {
            const cv::Point2d m = ray(x + sx, y + sy);
            sum += shade(here, origin, Rt * cv::Vec3d(m.x, m.y, 1.0), L, S);
          }
        }
        out.at<float>(y, x) = static_cast<float>(0.25 * sum);
      }
    }
  }
  cv::GaussianBlur(out, out, cv::Size(0, 0), 0.8);
  cv::Mat noise(size, CV_32F);
  cv::RNG rng(right ? 2 : 1);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 2.0);
  out += noise;
  cv::Mat grey;
  out.convertTo(grey, CV_8U);
  return grey;
}

}  // namespace

std::pair<cv::Mat, cv::Mat> warm_up_pair(const StereoCalibration& calib) {
  if (calib.image_width <= 0 || calib.image_height <= 0) return {};
  const double f = calib.M1(0, 0);
  const double z = std::clamp(f * calib.baseline_mm() / kDisparityPx, 200.0, 10000.0);
  const double L = kWidthShare * calib.image_width * z / f, S = 0.62 * L;
  // Four boxes, 2 x 2 around the image centre: both of the pipeline's workers get labels. Each
  // turned in the image and tilted about its own axis, none by a special angle.
  const double turn_deg[4] = {20, -25, 35, -40};
  const double tilt_deg[4] = {10, -8, 6, -12};
  std::vector<Box> boxes;
  for (int i = 0; i < 4; ++i) {
    const double a = turn_deg[i] * CV_PI / 180, tilt = tilt_deg[i] * CV_PI / 180;
    const cv::Vec3d ax(std::cos(a), std::sin(a), 0);
    const cv::Vec3d side(-std::sin(a), std::cos(a), 0);
    const cv::Vec3d ay = std::cos(tilt) * side + std::sin(tilt) * cv::Vec3d(0, 0, 1);
    const double half = 0.5 * kBoxSpacing * L;
    const cv::Vec3d centre((i % 2 ? 1 : -1) * half, (i / 2 ? 1 : -1) * half, z);
    boxes.push_back({centre, ax, ay});
  }
  return {render(calib, false, boxes, L, S), render(calib, true, boxes, L, S)};
}

}  // namespace labelpose
