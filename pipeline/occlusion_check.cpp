// SPDX-License-Identifier: Apache-2.0
#include "pipeline/occlusion_check.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "pipeline/image_sampling.hpp"
#include "pipeline/lens_distortion.hpp"

namespace labelpose {
namespace {

// Both images are smoothed this much first (px): it takes the edge of print out of a sub-pixel
// registration error and most of a blur difference between the cameras.
constexpr double kSmoothSigmaPx = 1.0;
constexpr int kPadPx = 4;
// Fewer pixels seen by both cameras than this, and the check says nothing.
constexpr int kMinPixels = 64;
// The label is compared on a quincunx grid, every other pixel in a checkerboard: after the
// kSmoothSigmaPx smoothing, neighbouring pixels' residuals are correlated, and what hides part of a
// label hides a stretch of many pixels. Each sample stands for two pixels. On bench seeds 1-9,
// both geometries, no true positive changed; two labels partly hidden (5-7 % and 0.9 % of their
// pixels), which had passed the check near its bar, now fail it (docs/performance.md, stop 22).
constexpr int kPixelsPerSample = 2;
constexpr int kMinSamples = kMinPixels / kPixelsPerSample;
// Pixels this bright in either image are left out: a specular highlight differs between the
// cameras without anything in front of the label.
constexpr float kClippedGrey = 250;
// The band along the outline that the quarters leave out (inset_px), from this far inside the
// outline to this far (px), every pixel: where a closer box just clips a corner or a side, all
// it hides lies there. The outline's own edge, within kBandInsetPx, is left out.
constexpr double kBandInsetPx = 0.5;
constexpr double kBandDepthPx = 2.5;
// A band pixel disagrees beyond this margin over the bar of the quarters (or of the band's own
// spread); the disagreeing ones are counted per stretch of this many px along the outline. On
// bench seeds 1-12, both geometries, no label seen whole had a band pixel beyond the quarters'
// bar itself (docs/performance.md, stop 33).
constexpr double kBandMargin = 1.25;
constexpr double kBandStretchPx = 12;

double median_of(std::vector<double>& v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

OcclusionCheck check_occlusion(const cv::Mat& left_gray, const cv::Mat& right_gray,
                               const StereoCalibration& calib,
                               const std::array<cv::Point2d, 4>& corners_left_px,
                               const Plane& plane, double threshold_grey, double inset_px,
                               const PixelRays* left_rays) {
  OcclusionCheck out;
  if (left_gray.empty() || right_gray.empty() || left_gray.type() != CV_8UC1 ||
      right_gray.type() != CV_8UC1)
    return out;
  // The label's own coordinates (u, v) in [0, 1]^2: corner k at the k-th corner of the square.
  const std::array<cv::Point2f, 4> square{cv::Point2f(0, 0), cv::Point2f(1, 0), cv::Point2f(1, 1),
                                          cv::Point2f(0, 1)};
  std::array<cv::Point2f, 4> quad{};
  for (int k = 0; k < 4; ++k) quad[k] = cv::Point2f(corners_left_px[k]);
  const cv::Matx33d to_label(cv::getPerspectiveTransform(quad.data(), square.data()));
  const double side_u = 0.5 * (cv::norm(corners_left_px[1] - corners_left_px[0]) +
                               cv::norm(corners_left_px[2] - corners_left_px[3]));
  const double side_v = 0.5 * (cv::norm(corners_left_px[3] - corners_left_px[0]) +
                               cv::norm(corners_left_px[2] - corners_left_px[1]));
  if (!(side_u > 4 * inset_px && side_v > 4 * inset_px)) return out;
  const double eu = inset_px / side_u, ev = inset_px / side_v;

  const cv::Rect limits(0, 0, left_gray.cols, left_gray.rows);
  const cv::Rect box =
      cv::boundingRect(std::vector<cv::Point2f>(quad.begin(), quad.end())) & limits;
  // Interior samples first (the quincunx), then the band along the outline (every pixel), each
  // band pixel with its place along the outline (px from corner 0, around through corners 1-3).
  std::vector<cv::Point> px;
  std::vector<int> quarter;
  std::vector<cv::Point> band_px;
  std::vector<double> band_at;
  // Every pixel of the box now, not every other: to_label is carried along each row by its first
  // column and divided once (0.77 against 1.00 ms a label on six close bench scenes, where the
  // quarters alone took 0.73 ms).
  const cv::Vec3d step(to_label(0, 0), to_label(1, 0), to_label(2, 0));
  for (int y = box.y; y < box.br().y; ++y) {
    cv::Vec3d h = to_label * cv::Vec3d(box.x, y, 1.0);
    for (int x = box.x; x < box.br().x; ++x, h += step) {
      if (!(std::abs(h[2]) > 1e-12)) continue;
      const double inv = 1.0 / h[2];
      const double u = h[0] * inv, v = h[1] * inv;
      if (u < 0 || u > 1 || v < 0 || v > 1) continue;
      const double du = std::min(u, 1 - u) * side_u, dv = std::min(v, 1 - v) * side_v;
      if (std::min(du, dv) >= kBandInsetPx && std::min(du, dv) < kBandDepthPx) {
        band_px.emplace_back(x, y);
        band_at.push_back(
            dv <= du ? (v < 0.5 ? u * side_u : 2 * side_u + side_v - u * side_u)
                     : (u > 0.5 ? side_u + v * side_v : 2 * side_u + 2 * side_v - v * side_v));
      }
      if (((x + y) & 1) != 0 || u < eu || u > 1 - eu || v < ev || v > 1 - ev) continue;
      px.emplace_back(x, y);
      quarter.push_back(u < 0.5 ? (v < 0.5 ? 0 : 3) : (v < 0.5 ? 1 : 2));
    }
  }
  const int interior = static_cast<int>(px.size());
  if (interior < kMinSamples) return out;
  px.insert(px.end(), band_px.begin(), band_px.end());
  quarter.insert(quarter.end(), band_px.size(), -1);

  std::vector<cv::Point2d> norm;
  if (left_rays != nullptr && left_rays->image_size() == left_gray.size()) {
    left_rays->lookup(px, norm);
  } else {
    std::vector<cv::Point2d> raw(px.begin(), px.end());
    cv::undistortPoints(raw, norm, calib.M1, calib.D1);
  }
  std::vector<cv::Point3d> in_right;
  std::vector<int> kept;  // index into px of each in_right
  in_right.reserve(px.size());
  for (size_t i = 0; i < px.size(); ++i) {
    cv::Vec3d on_plane;
    if (!ray_plane(plane, norm[i], on_plane)) continue;
    const cv::Vec3d X = calib.R * on_plane + calib.T;
    if (!(X[2] > 1)) continue;
    in_right.emplace_back(X[0], X[1], X[2]);
    kept.push_back(static_cast<int>(i));
  }
  if (std::count_if(kept.begin(), kept.end(), [&](int i) { return i < interior; }) < kMinSamples)
    return out;
  std::vector<cv::Point2d> rpx;
  if (const auto lens = LensDistortion::from(calib.D2, "D2")) {
    rpx.resize(in_right.size());
    for (size_t i = 0; i < in_right.size(); ++i) {
      const cv::Point3d& X = in_right[i];
      rpx[i] = lens->to_pixel(calib.M2, X.x / X.z, X.y / X.z);
    }
  } else {
    cv::projectPoints(in_right, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), calib.M2, calib.D2, rpx);
  }

  // Smoothed copies of the two regions.
  auto smoothed = [](const cv::Mat& img, cv::Rect r) {
    r = cv::Rect(r.x - kPadPx, r.y - kPadPx, r.width + 2 * kPadPx, r.height + 2 * kPadPx) &
        cv::Rect(0, 0, img.cols, img.rows);
    cv::Mat f;
    img(r).convertTo(f, CV_32F);
    cv::GaussianBlur(f, f, cv::Size(0, 0), kSmoothSigmaPx);
    return std::make_pair(f, r.tl());
  };
  cv::Rect2d rbox(rpx.front(), rpx.front());
  for (const auto& p : rpx) rbox |= cv::Rect2d(p, cv::Size2d(1, 1));
  const cv::Rect rlimits(0, 0, right_gray.cols, right_gray.rows);
  const cv::Rect rroi = cv::Rect(cv::Point(static_cast<int>(std::floor(rbox.x)) - 1,
                                           static_cast<int>(std::floor(rbox.y)) - 1),
                                 cv::Point(static_cast<int>(std::ceil(rbox.br().x)) + 2,
                                           static_cast<int>(std::ceil(rbox.br().y)) + 2)) &
                        rlimits;
  if (rroi.area() <= 0) return out;
  const auto [lf, lo] = smoothed(left_gray, box);
  const auto [rf, ro] = smoothed(right_gray, rroi);
  std::vector<double> a, b;
  std::vector<int> q, from;  // q: quarter, -1 for the band; from: index into px
  a.reserve(rpx.size());
  b.reserve(rpx.size());
  for (size_t i = 0; i < rpx.size(); ++i) {
    double rv = 0;
    if (!sample_bilinear<float>(rf, rpx[i].x - ro.x, rpx[i].y - ro.y, rv)) continue;
    const cv::Point& lp = px[kept[i]];
    if (left_gray.at<std::uint8_t>(lp) >= kClippedGrey ||
        right_gray.at<std::uint8_t>(cvRound(rpx[i].y), cvRound(rpx[i].x)) >= kClippedGrey)
      continue;
    a.push_back(lf.at<float>(lp.y - lo.y, lp.x - lo.x));
    b.push_back(rv);
    q.push_back(quarter[kept[i]]);
    from.push_back(kept[i]);
  }
  const int n = static_cast<int>(a.size());
  if (std::count_if(q.begin(), q.end(), [](int k) { return k >= 0; }) < kMinSamples) return out;

  // right = gain * left + offset, fitted on the pixels that agree (an occluded stretch would pull
  // a plain least-squares fit toward it): least squares, then refitted three times on the pixels
  // within 2.5 robust sigmas.
  double gain = 1, offset = 0, sigma = 1e9;
  std::vector<double> res(n);
  for (int it = 0; it < 4; ++it) {
    double sw = 0, sa = 0, sb = 0, saa = 0, sab = 0;
    for (int i = 0; i < n; ++i) {
      const double r = b[i] - (gain * a[i] + offset);
      if (q[i] < 0 || (it > 0 && std::abs(r) > 2.5 * sigma)) continue;
      sw += 1;
      sa += a[i];
      sb += b[i];
      saa += a[i] * a[i];
      sab += a[i] * b[i];
    }
    if (sw < kMinSamples) break;
    const double var = saa - sa * sa / sw;
    if (var > 1e-6 * sw) {
      gain = (sab - sa * sb / sw) / var;
      offset = (sb - gain * sa) / sw;
    } else {
      gain = 1;
      offset = (sb - sa) / sw;
    }
    std::vector<double> tmp;
    tmp.reserve(n);
    for (int i = 0; i < n; ++i) {
      res[i] = std::abs(b[i] - (gain * a[i] + offset));
      if (q[i] >= 0) tmp.push_back(res[i]);
    }
    sigma = std::max(0.5, 1.4826 * median_of(tmp));
  }
  out.noise_grey = sigma;
  const double thr = std::max(threshold_grey, 5.0 * sigma);
  std::array<int, 4> count{}, bad{};
  std::vector<double> band_res, bad_at;
  for (int i = 0; i < n; ++i) {
    if (q[i] < 0) {
      band_res.push_back(res[i]);
      continue;
    }
    ++count[q[i]];
    if (res[i] > thr) ++bad[q[i]];
  }
  // The band: its own spread as well (the outline's edge is where a blur difference between the
  // cameras and the corners' sub-pixel error show), and a margin over the interior's bar.
  const double band_thr = kBandMargin * std::max(thr, 5.0 * 1.4826 * median_of(band_res));
  for (int i = 0; i < n; ++i)
    if (q[i] < 0 && res[i] > band_thr) bad_at.push_back(band_at[from[i] - interior]);
  std::sort(bad_at.begin(), bad_at.end());
  const double perimeter = 2 * (side_u + side_v);
  const int nb = static_cast<int>(bad_at.size());
  for (int i = 0, j = 0; i < nb; ++i) {  // the stretch from bad_at[i] on, around the corner 0
    j = std::max(j, i);
    while (j < i + nb && bad_at[j % nb] + (j >= nb ? perimeter : 0) - bad_at[i] < kBandStretchPx)
      ++j;
    out.outline_disagreeing = std::max(out.outline_disagreeing, j - i);
  }
  for (int k = 0; k < 4; ++k) {
    out.disagreeing[k] = count[k] > 0 ? static_cast<double>(bad[k]) / count[k] : 0;
    out.worst = std::max(out.worst, out.disagreeing[k]);
  }
  out.pixels = kPixelsPerSample * (count[0] + count[1] + count[2] + count[3]);
  out.ok = true;
  return out;
}

}  // namespace labelpose
