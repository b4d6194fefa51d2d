// SPDX-License-Identifier: Apache-2.0
// The warm-up pair: a ray cast per pixel of the box's region through each camera's lens model.
// (The test scene renderer does far more; this is the least that gives every stage work, and the
// pipeline may not use test code.)
#include "pipeline/warm_up.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "pipeline/pixel_rays.hpp"

namespace labelpose {
namespace {

constexpr double kDisparityPx = 48;      // sets the distance: f * baseline / this
constexpr double kWidthShare = 1.0 / 6;  // the label's long side, as a share of the image width
constexpr double kBoxHalf = 0.8;         // the box's half side, in label lengths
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

cv::Mat render(const StereoCalibration& c, bool right, const cv::Vec3d& centre, const cv::Vec3d& ax,
               const cv::Vec3d& ay, double L, double S) {
  const cv::Size size(c.image_width, c.image_height);
  const cv::Matx33d& M = right ? c.M2 : c.M1;
  const cv::Mat& D = right ? c.D2 : c.D1;
  // The camera in the left frame: x_cam = R_c * x_left + T_c.
  const cv::Matx33d Rc = right ? c.R : cv::Matx33d::eye();
  const cv::Vec3d Tc = right ? c.T : cv::Vec3d(0, 0, 0);
  const cv::Vec3d origin = -(Rc.t() * Tc);
  const cv::Vec3d n = ax.cross(ay);

  // The box's outline in this image bounds the pixels to cast.
  std::vector<cv::Point3d> outline;
  for (const double su : {-1.0, 1.0})
    for (const double sv : {-1.0, 1.0})
      outline.emplace_back(cv::Point3d(centre + kBoxHalf * L * (su * ax + sv * ay)));
  std::vector<cv::Point2d> img;
  cv::Mat rvec;
  cv::Rodrigues(cv::Mat(Rc), rvec);
  cv::projectPoints(outline, rvec, cv::Mat(Tc), cv::Mat(M), D, img);
  cv::Rect2d bound(img.front(), img.front());
  for (const auto& p : img) bound |= cv::Rect2d(p, cv::Size2d(1, 1));
  const cv::Rect roi =
      cv::Rect(cv::Point(static_cast<int>(bound.x) - 8, static_cast<int>(bound.y) - 8),
               cv::Point(static_cast<int>(bound.br().x) + 9, static_cast<int>(bound.br().y) + 9)) &
      cv::Rect(cv::Point(0, 0), size);

  cv::Mat out(size, CV_32F, cv::Scalar(kFloorGrey));
  if (roi.area() > 0) {
    std::vector<cv::Point2d> px, nrm;
    px.reserve(static_cast<size_t>(roi.area()));
    for (int y = roi.y; y < roi.br().y; ++y)
      for (int x = roi.x; x < roi.br().x; ++x) px.emplace_back(x, y);
    undistort_points_precise(px, M, D, nrm);
    for (size_t i = 0; i < px.size(); ++i) {
      const cv::Vec3d d = Rc.t() * cv::Vec3d(nrm[i].x, nrm[i].y, 1.0);
      const double den = n.dot(d);
      if (std::abs(den) < 1e-12) continue;
      const double t = n.dot(centre - origin) / den;
      if (t <= 0) continue;
      const cv::Vec3d rel = origin + t * d - centre;
      out.at<float>(static_cast<int>(px[i].y), static_cast<int>(px[i].x)) =
          static_cast<float>(albedo(ax.dot(rel), ay.dot(rel), L, S));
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
  // Turned 20 degrees in the image and tilted 10 degrees about its long side: no special case.
  const double a = 20 * CV_PI / 180, tilt = 10 * CV_PI / 180;
  const cv::Vec3d ax(std::cos(a), std::sin(a), 0);
  const cv::Vec3d side(-std::sin(a), std::cos(a), 0);
  const cv::Vec3d ay = std::cos(tilt) * side + std::sin(tilt) * cv::Vec3d(0, 0, 1);
  const cv::Vec3d centre(0, 0, z);
  return {render(calib, false, centre, ax, ay, L, S), render(calib, true, centre, ax, ay, L, S)};
}

}  // namespace labelpose
