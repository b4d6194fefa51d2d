// SPDX-License-Identifier: Apache-2.0
// Direct photometric plane refinement: robust Gauss-Newton / Levenberg-Marquardt on the left label
// patch warped into the right image through the plane-induced mapping, coarse to fine.
//
// Written by hand because OpenCV has no plane-parametrised stereo alignment (findTransformECC
// aligns a 2D homography and knows neither the calibration nor the lens distortion, so it cannot
// constrain the warp to the three degrees of freedom of a plane).
#include "pipeline/photometric_refiner.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "pipeline/edge_refiner.hpp"
#include "pipeline/image_sampling.hpp"
#include "pipeline/lens_distortion.hpp"
#include "pipeline/pixel_rays.hpp"

namespace labelpose {

PlaneInLeft plane_from_point_normal(const cv::Vec3d& point_mm, const cv::Vec3d& normal) {
  cv::Vec3d n = normal / cv::norm(normal);
  if (n.dot(point_mm) > 0) n = -n;
  return PlaneInLeft{n, -n.dot(point_mm)};
}

bool intersect_ray(const PlaneInLeft& plane, const cv::Point2d& normalised, cv::Vec3d& point_mm) {
  const cv::Vec3d ray(normalised.x, normalised.y, 1.0);
  const double denom = plane.normal.dot(ray);
  if (std::abs(denom) < 1e-9) return false;
  const double z = -plane.distance_mm / denom;
  if (!(z > 0)) return false;
  point_mm = ray * z;
  return true;
}

Status PhotometricRefinerOptions::validate() const {
  if (levels < 1 || levels > 6) return Status::Fail("photometric_refiner.levels must be in 1..6");
  if (max_iterations < 1) return Status::Fail("photometric_refiner.max_iterations must be >= 1");
  if (!(ring_px >= 0)) return Status::Fail("photometric_refiner.ring_px must be >= 0");
  if (!(presmooth_sigma >= 0))
    return Status::Fail("photometric_refiner.presmooth_sigma must be >= 0");
  if (!(huber_k > 0)) return Status::Fail("photometric_refiner.huber_k must be > 0");
  if (saturation_grey < 1 || saturation_grey > 256)
    return Status::Fail("photometric_refiner.saturation_grey must be in 1..256");
  if (!(max_depth_change_mm > 0))
    return Status::Fail("photometric_refiner.max_depth_change_mm must be > 0");
  if (!(max_normal_change_deg > 0))
    return Status::Fail("photometric_refiner.max_normal_change_deg must be > 0");
  if (!(max_rms_grey > 0)) return Status::Fail("photometric_refiner.max_rms_grey must be > 0");
  if (!(max_rms_fraction > 0))
    return Status::Fail("photometric_refiner.max_rms_fraction must be > 0");
  if (min_pixels < 10) return Status::Fail("photometric_refiner.min_pixels must be >= 10");
  if (quarter_grid_min_pixels < 0)
    return Status::Fail("photometric_refiner.quarter_grid_min_pixels must be >= 0");
  return Status::Ok();
}

namespace {

constexpr int kParams = 7;  // 3 plane (scaled inverse depth) + gain, gain x/y gradient, offset
// The levels are sampled on a quincunx grid, every other pixel in a checkerboard, when both
// patches are smoothed by at least kQuincunxMinSigmaPx (pre-smoothing and blur matching). Those
// samples hold the patch's spectrum up to 0.5 cycles/px along the rows and columns, as every
// pixel does, and lose only the diagonal corners beyond |fx| + |fy| = 0.5, where a Gaussian of
// sigma 1 px leaves under 9 % of the amplitude (30 % at 0.7 px, before the lens's own blur). The
// noise of neighbouring pixels is correlated by the same smoothing. On bench seeds 1-9, both
// geometries, the finest level's grid kept every count, centroid means within 0.001 mm and normal
// means within 0.01 deg, at half that level's work (docs/performance.md, stop 22). The coarser
// levels, smoothed further by the pyramid, only bring the finest one into its basin.
// Every second row and column at the finest level cost up to 0.009 mm and 0.02 deg on the paper
// geometry's labels (stop 22), but on regions over quarter_grid_min_pixels (most labels at the
// close geometry, 0.7-1.0 m) only 0.001 mm and 0.003 deg: there the pixel noise's share of the
// error is small (stop 26).
constexpr double kQuincunxMinSigmaPx = 0.7;
using Vec7 = Eigen::Matrix<double, kParams, 1>;
using Mat7 = Eigen::Matrix<double, kParams, kParams>;

// Image, gradients and offset of one pyramid level of a region of interest.
struct Level {
  cv::Mat img;       // CV_32F
  cv::Mat img_grad;  // CV_32FC3 (with_gradients): img, d/dx, d/dy side by side per pixel
  double scale = 1;  // full-resolution pixels per level pixel
  cv::Point origin;  // full-resolution pixel of level pixel (0, 0)
};

// Bilinear samples of the three channels of a CV_32FC3 image at (x, y), as sample_bilinear
// takes each (the same arithmetic, channel by channel); false outside the area where all four
// neighbours exist. One address and one set of weights for the three: accumulate's inner loop.
bool sample_bilinear3(const cv::Mat& img, double x, double y, double& v0, double& v1, double& v2) {
  if (!(x >= 0 && y >= 0 && x < img.cols - 1 && y < img.rows - 1)) return false;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  const float* r0 = img.ptr<float>(y0) + 3 * x0;
  const float* r1 = img.ptr<float>(y0 + 1) + 3 * x0;
  v0 = (1 - fy) * ((1 - fx) * r0[0] + fx * r0[3]) + fy * ((1 - fx) * r1[0] + fx * r1[3]);
  v1 = (1 - fy) * ((1 - fx) * r0[1] + fx * r0[4]) + fy * ((1 - fx) * r1[1] + fx * r1[4]);
  v2 = (1 - fy) * ((1 - fx) * r0[2] + fx * r0[5]) + fy * ((1 - fx) * r1[2] + fx * r1[5]);
  return true;
}

// `with_gradients`: also img_grad (the right image's levels, which accumulate samples).
std::vector<Level> build_pyramid(const cv::Mat& gray, const cv::Rect& roi, double sigma, int levels,
                                 bool with_gradients) {
  std::vector<Level> out(levels);
  cv::Mat f;
  gray(roi).convertTo(f, CV_32F);
  if (sigma > 0.05) cv::GaussianBlur(f, f, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  for (int l = 0; l < levels; ++l) {
    if (l > 0) cv::pyrDown(out[l - 1].img, f);
    out[l].img = f;
    out[l].scale = std::ldexp(1.0, l);
    out[l].origin = roi.tl();
    if (!with_gradients) continue;
    cv::Mat planes[3];
    planes[0] = out[l].img;
    cv::Sobel(out[l].img, planes[1], CV_32F, 1, 0, 1, 0.5, 0, cv::BORDER_REPLICATE);
    cv::Sobel(out[l].img, planes[2], CV_32F, 0, 1, 1, 0.5, 0, cv::BORDER_REPLICATE);
    cv::merge(planes, 3, out[l].img_grad);
  }
  return out;
}

// One left sample: its undistorted normalised ray, its intensity and its photometric position.
struct Sample {
  double x, y;     // normalised left coordinates
  double left;     // left intensity at this level
  double xi, eta;  // position in the patch, about [-1, 1], for the gain gradient
  cv::Vec3d Rm;    // R * (x, y, 1): the part of the right ray that the plane does not change
};

struct Camera {
  cv::Matx33d K;
  LensDistortion dist;
};

struct Problem {
  const Camera* right = nullptr;
  cv::Matx33d R;
  cv::Vec3d T;
  double fb = 1;  // focal length times baseline: inverse depth times fb is about disparity (px)
  const Level* level = nullptr;
  // Right pixels at or over saturation_grey (CV_8U), over the right region of interest (its pixel
  // (0, 0) is right_origin); level 0 only.
  const cv::Mat* saturated = nullptr;
  cv::Point right_origin;
  double huber_k = 10;
  int saturation_grey = 250;
};

struct Accumulation {
  Mat7 H = Mat7::Zero();
  Vec7 g = Vec7::Zero();
  double cost = 0;  // robust cost
  double weighted_ss = 0;
  double weight_sum = 0;
  int n = 0;
};

// std::lround(x) for 0 <= x < 2^31 (half rounds up), inline: the library call was 0.6 % of a
// pair's CPU in accumulate(). x - t is exact there.
int round_non_negative(double x) {
  const int t = static_cast<int>(x);
  return t + (x - t >= 0.5 ? 1 : 0);
}

// Residual r = I_right(warp) - (gain + gx*xi + gy*eta) * I_left - offset, and its Jacobian.
Accumulation accumulate(const Problem& pb, const std::vector<Sample>& samples, const Vec7& theta) {
  Accumulation acc;
  const Level& lv = *pb.level;
  const double inv_scale = 1.0 / lv.scale;
  const double a = theta[0] / pb.fb, b = theta[1] / pb.fb, c = theta[2] / pb.fb;
  const cv::Matx33d& K = pb.right->K;
  // H's upper triangle row by row, and g, in plain arrays the loops below update fully unrolled:
  // through Eigen's matrices the compiler kept a loop with every element loaded and stored.
  double h[kParams * (kParams + 1) / 2] = {};
  double g[kParams] = {};
  for (const Sample& s : samples) {
    const double w = a * s.x + b * s.y + c;  // inverse depth (1/mm)
    if (!(w > 0)) continue;
    // Homogeneous right ray R*m + T*w for m = (x, y, 1): exact for any plane.
    const double n0 = s.Rm[0] + pb.T[0] * w;
    const double n1 = s.Rm[1] + pb.T[1] * w;
    const double n2 = s.Rm[2] + pb.T[2] * w;
    if (!(n2 > 1e-6)) continue;
    const double xr = n0 / n2, yr = n1 / n2;
    double xd, yd, Jd[4];
    pb.right->dist.apply(xr, yr, xd, yd, Jd);
    const double u = K(0, 0) * xd + K(0, 1) * yd + K(0, 2);
    const double v = K(1, 1) * yd + K(1, 2);
    const double lu = (u - pb.right_origin.x) * inv_scale,
                 lv_ = (v - pb.right_origin.y) * inv_scale;
    double ir = 0, gxr = 0, gyr = 0;
    if (!sample_bilinear3(lv.img_grad, lu, lv_, ir, gxr, gyr)) continue;
    if (pb.saturated) {
      // Inside the mask: level 0 samples lie within the region (sample_bilinear above).
      const int iu = round_non_negative(u) - pb.right_origin.x,
                iv = round_non_negative(v) - pb.right_origin.y;
      if (iu >= 0 && iv >= 0 && iu < pb.saturated->cols && iv < pb.saturated->rows &&
          pb.saturated->at<std::uint8_t>(iv, iu))
        continue;
    } else if (ir >= pb.saturation_grey) {
      continue;
    }
    // d(xr, yr)/dw, then through the distortion and the camera matrix to level pixels.
    const double dxr = (pb.T[0] * n2 - n0 * pb.T[2]) / (n2 * n2);
    const double dyr = (pb.T[1] * n2 - n1 * pb.T[2]) / (n2 * n2);
    const double dxd = Jd[0] * dxr + Jd[1] * dyr, dyd = Jd[2] * dxr + Jd[3] * dyr;
    const double du = (K(0, 0) * dxd + K(0, 1) * dyd) * inv_scale, dv = K(1, 1) * dyd * inv_scale;
    const double dr_dw = (gxr * du + gyr * dv) / pb.fb;  // per unit of scaled theta

    const double gain = theta[3] + theta[4] * s.xi + theta[5] * s.eta;
    const double r = ir - gain * s.left - theta[6];
    const double J[kParams] = {dr_dw * s.x,    dr_dw * s.y,     dr_dw, -s.left,
                               -s.left * s.xi, -s.left * s.eta, -1.0};
    const double ar = std::abs(r);
    const double wt = ar <= pb.huber_k ? 1.0 : pb.huber_k / ar;
    // Upper triangle by hand: Eigen's rankUpdate on a fixed 7x7 costs several times more here.
    int e = 0;
#pragma GCC unroll 7
    for (int i = 0; i < kParams; ++i) {
      const double wj = wt * J[i];
#pragma GCC unroll 7
      for (int k = i; k < kParams; ++k) h[e++] += wj * J[k];
      g[i] += wj * r;
    }
    acc.cost += ar <= pb.huber_k ? 0.5 * r * r : pb.huber_k * (ar - 0.5 * pb.huber_k);
    acc.weighted_ss += wt * r * r;
    acc.weight_sum += wt;
    ++acc.n;
  }
  int e = 0;
  for (int i = 0; i < kParams; ++i) {
    for (int k = i; k < kParams; ++k) acc.H(i, k) = acc.H(k, i) = h[e++];
    acc.g[i] = g[i];
  }
  return acc;
}

// The ring is box top only where no other edge is near: a label sits on its box with a margin of
// its own, and where that margin is narrower than the ring, the box's edge and what lies past it
// (the floor, another box, at another depth) enter the ring with the blur. On bench seed 1 a
// label 8-10 px from its box's edge came out 0.8 mm deep, 1.5 degrees off, from a noise-free
// render with the exact blur (0.34 mm, 0.05 degrees without those pixels). Ring pixels within
// kOtherEdgeReachPx of an edge at least kOtherEdgeFraction as strong as the outline's median
// edge, outside the outline's own profile (kOutlineProfilePx), are left out.
constexpr int kOutlineProfilePx = 3;  // the outline edge's blur and pre-smoothing, some 3 sigma
constexpr int kOtherEdgeReachPx = 3;  // the same for the other edge
constexpr double kOtherEdgeFraction = 0.5;

cv::Mat ellipse(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

void leave_out_other_edges(const cv::Mat& gray_roi, const cv::Mat& label_mask, cv::Mat& mask) {
  cv::Mat g, gx, gy, magnitude;
  gray_roi.convertTo(g, CV_32F);
  cv::GaussianBlur(g, g, cv::Size(0, 0), 1.0);
  cv::Sobel(g, gx, CV_32F, 1, 0, 3, 0.125);
  cv::Sobel(g, gy, CV_32F, 0, 1, 3, 0.125);
  cv::magnitude(gx, gy, magnitude);
  // The outline's edge strength: the median gradient within a pixel of the polygon's boundary.
  cv::Mat inside, around;
  cv::erode(label_mask, inside, cv::Mat());
  cv::dilate(label_mask, around, cv::Mat());
  std::vector<float> on_outline;
  for (int y = 0; y < magnitude.rows; ++y) {
    const float* m = magnitude.ptr<float>(y);
    const std::uint8_t* in = inside.ptr<std::uint8_t>(y);
    const std::uint8_t* ar = around.ptr<std::uint8_t>(y);
    for (int x = 0; x < magnitude.cols; ++x)
      if (ar[x] && !in[x]) on_outline.push_back(m[x]);
  }
  if (on_outline.empty()) return;
  std::nth_element(on_outline.begin(), on_outline.begin() + on_outline.size() / 2,
                   on_outline.end());
  const double strong = kOtherEdgeFraction * on_outline[on_outline.size() / 2];
  cv::Mat profile;
  cv::dilate(label_mask, profile, ellipse(kOutlineProfilePx));
  cv::Mat other = (magnitude > strong) & ~profile;
  cv::dilate(other, other, ellipse(kOtherEdgeReachPx));
  mask.setTo(0, other & ~label_mask);
}

cv::Vec3d abc_from_plane(const PlaneInLeft& p) { return -p.normal / p.distance_mm; }

PlaneInLeft plane_from_abc(const cv::Vec3d& abc) {
  const double len = cv::norm(abc);
  return PlaneInLeft{-abc / len, 1.0 / len};
}

}  // namespace

PlaneRefinement refine_plane_photometric(const cv::Mat& left_gray, const cv::Mat& right_gray,
                                         const StereoCalibration& calib,
                                         const std::array<cv::Point2d, 4>& label_corners_left_px,
                                         const PlaneInLeft& initial,
                                         const PhotometricRefinerOptions& options,
                                         const PixelRays* left_rays, OutlineBlur known_blur) {
  PlaneRefinement out;
  out.plane = initial;
  auto fail = [&out](std::string message) {
    out.ok = false;
    out.message = "photometric refiner: " + std::move(message);
    return out;
  };
  if (const Status s = options.validate(); !s) return fail(s.error());
  if (left_gray.empty() || right_gray.empty() || left_gray.type() != CV_8UC1 ||
      right_gray.type() != CV_8UC1)
    return fail("images must be non-empty CV_8UC1");
  if (!(initial.distance_mm > 0) || !(std::abs(cv::norm(initial.normal) - 1) < 1e-6))
    return fail("initial plane needs a unit normal and distance_mm > 0");
  auto right_dist = LensDistortion::from(calib.D2, "D2");
  if (!right_dist) return fail(right_dist.error());
  const Camera right_cam{calib.M2, *right_dist};

  // Left region: the label quad widened by the ring, where the outline's gradients live.
  std::vector<cv::Point> quad;
  for (const auto& p : label_corners_left_px)
    quad.emplace_back(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  const int ring = static_cast<int>(std::ceil(options.ring_px));
  const int margin = ring + 3 * (1 << (options.levels - 1)) + 4;
  cv::Rect left_roi = cv::boundingRect(quad);
  left_roi = cv::Rect(left_roi.x - margin, left_roi.y - margin, left_roi.width + 2 * margin,
                      left_roi.height + 2 * margin) &
             cv::Rect(0, 0, left_gray.cols, left_gray.rows);
  if (left_roi.area() <= 0) return fail("label is outside the left image");
  cv::Mat mask = cv::Mat::zeros(left_roi.size(), CV_8U);
  std::vector<cv::Point> local;
  for (const auto& p : quad) local.push_back(p - left_roi.tl());
  cv::fillConvexPoly(mask, local, cv::Scalar(255));
  if (ring > 0) {
    const cv::Mat label_mask = mask.clone();
    cv::dilate(mask, mask, ellipse(ring));
    leave_out_other_edges(left_gray(left_roi), label_mask, mask);
  }

  // Right corners through the initial plane: they locate the right region and its outline.
  std::vector<cv::Point2d> corners_in(label_corners_left_px.begin(), label_corners_left_px.end());
  std::vector<cv::Point2d> corners_norm;
  undistort_points_precise(corners_in, calib.M1, calib.D1, corners_norm);
  cv::Point2d centre_norm(0, 0);
  for (const auto& p : corners_norm) centre_norm += p * 0.25;
  std::vector<cv::Point3d> corners_right_3d;
  for (const auto& p : corners_norm) {
    cv::Vec3d X;
    if (!intersect_ray(initial, p, X)) return fail("initial plane does not meet a corner ray");
    const cv::Vec3d Xr = calib.R * X + calib.T;
    corners_right_3d.emplace_back(Xr[0], Xr[1], Xr[2]);
  }
  std::vector<cv::Point2d> corners_right_px;
  cv::projectPoints(corners_right_3d, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), calib.M2, calib.D2,
                    corners_right_px);
  std::vector<cv::Point> quad_right;
  for (const auto& p : corners_right_px)
    quad_right.emplace_back(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)));
  // The right margin also absorbs how far the plane may move before it is rejected anyway.
  const int right_margin = margin + 8;
  cv::Rect right_roi = cv::boundingRect(quad_right);
  right_roi = cv::Rect(right_roi.x - right_margin, right_roi.y - right_margin,
                       right_roi.width + 2 * right_margin, right_roi.height + 2 * right_margin) &
              cv::Rect(0, 0, right_gray.cols, right_gray.rows);
  if (right_roi.area() <= 0) return fail("label is outside the right image");

  // Blur matching: the sharper camera's patch is blurred by the difference of the edge blurs.
  double extra_left = 0, extra_right = 0;
  if (options.estimate_blur && known_blur.left_px > 0 && known_blur.right_px > 0) {
    out.blur_left_px = known_blur.left_px;
    out.blur_right_px = known_blur.right_px;
  } else if (options.estimate_blur) {
    EdgeRefinerOptions eo;
    eo.search_px = 2.0;
    std::array<cv::Point2d, 4> rc{};
    for (int i = 0; i < 4; ++i) rc[i] = corners_right_px[i];
    const QuadRefinement ql =
        refine_quad_edges(left_gray, label_corners_left_px, calib.M1, calib.D1, eo);
    const QuadRefinement qr = refine_quad_edges(right_gray, rc, calib.M2, calib.D2, eo);
    if (ql.ok && qr.ok && ql.edge_blur_px > 0 && qr.edge_blur_px > 0) {
      out.blur_left_px = ql.edge_blur_px;
      out.blur_right_px = qr.edge_blur_px;
    }
  }
  if (out.blur_left_px > 0 && out.blur_right_px > 0) {
    const double d2 = out.blur_right_px * out.blur_right_px - out.blur_left_px * out.blur_left_px;
    (d2 > 0 ? extra_left : extra_right) = std::sqrt(std::abs(d2));
  }
  const double sigma_left = std::hypot(options.presmooth_sigma, extra_left);
  const double sigma_right = std::hypot(options.presmooth_sigma, extra_right);
  const std::vector<Level> left_pyr =
      build_pyramid(left_gray, left_roi, sigma_left, options.levels, false);
  const std::vector<Level> right_pyr =
      build_pyramid(right_gray, right_roi, sigma_right, options.levels, true);
  cv::Mat saturated;
  // Over the right region only: the whole image used to be compared, once per label.
  cv::compare(right_gray(right_roi), options.saturation_grey, saturated, cv::CMP_GE);
  cv::Mat left_saturated;
  cv::compare(left_gray(left_roi), options.saturation_grey, left_saturated, cv::CMP_GE);
  cv::dilate(left_saturated, left_saturated, cv::Mat());
  mask.setTo(0, left_saturated);

  const cv::Point2d roi_centre(left_roi.x + left_roi.width / 2.0,
                               left_roi.y + left_roi.height / 2.0);
  const double roi_half = std::max(left_roi.width, left_roi.height) / 2.0;

  Problem pb;
  pb.right = &right_cam;
  pb.R = calib.R;
  pb.T = calib.T;
  pb.fb = calib.M1(0, 0) * calib.baseline_mm();
  pb.right_origin = right_roi.tl();
  pb.huber_k = options.huber_k;
  pb.saturation_grey = options.saturation_grey;

  const cv::Vec3d abc0 = abc_from_plane(initial);
  Vec7 theta;
  theta << abc0[0] * pb.fb, abc0[1] * pb.fb, abc0[2] * pb.fb, 1.0, 0.0, 0.0, 0.0;
  // Gain and offset start from the patch means so the first steps are geometric.
  Mat7 final_H = Mat7::Zero();
  double final_sigma2 = 0;
  double left_spread = 0;

  const bool quincunx = std::min(sigma_left, sigma_right) >= kQuincunxMinSigmaPx;
  const bool quarter_finest = quincunx && cv::countNonZero(mask) > options.quarter_grid_min_pixels;
  for (int l = options.levels - 1; l >= 0; --l) {
    const Level& ll = left_pyr[l];
    const bool quarter = l == 0 && quarter_finest;
    const bool every_other = quincunx && !quarter;
    std::vector<cv::Point2d> px;
    std::vector<double> values;
    for (int y = 0; y < ll.img.rows; ++y) {
      const int my = static_cast<int>(y * ll.scale);
      if (my >= mask.rows) break;
      const std::uint8_t* mrow = mask.ptr<std::uint8_t>(my);
      const float* irow = ll.img.ptr<float>(y);
      for (int x = 0; x < ll.img.cols; ++x) {
        const int mx = static_cast<int>(x * ll.scale);
        if (mx >= mask.cols) break;
        if (!mrow[mx] || (every_other && ((x + y) & 1)) || (quarter && ((x | y) & 1))) continue;
        px.emplace_back(ll.origin.x + x * ll.scale, ll.origin.y + y * ll.scale);
        values.push_back(irow[x]);
      }
    }
    if (static_cast<int>(px.size()) < 30) continue;  // too coarse for this small label
    std::vector<cv::Point2d> norm;
    if (left_rays != nullptr && left_rays->image_size() == left_gray.size()) {
      // The samples sit on integer pixels (integer ROI origin, power-of-two level scale).
      std::vector<cv::Point> ipx(px.size());
      for (size_t i = 0; i < px.size(); ++i) ipx[i] = cv::Point(cvRound(px[i].x), cvRound(px[i].y));
      left_rays->lookup(ipx, norm);
    } else {
      undistort_points_precise(px, calib.M1, calib.D1, norm);
    }
    std::vector<Sample> samples(px.size());
    double mean_left = 0;
    for (size_t i = 0; i < px.size(); ++i) {
      const double x = norm[i].x, y = norm[i].y;
      const cv::Matx33d& R = pb.R;
      samples[i] = Sample{x,
                          y,
                          values[i],
                          (px[i].x - roi_centre.x) / roi_half,
                          (px[i].y - roi_centre.y) / roi_half,
                          {R(0, 0) * x + R(0, 1) * y + R(0, 2), R(1, 0) * x + R(1, 1) * y + R(1, 2),
                           R(2, 0) * x + R(2, 1) * y + R(2, 2)}};
      mean_left += values[i];
    }
    mean_left /= static_cast<double>(px.size());
    if (l == 0) {
      double ss = 0;
      for (const double v : values) ss += (v - mean_left) * (v - mean_left);
      left_spread = std::sqrt(ss / static_cast<double>(values.size()));
    }

    pb.level = &right_pyr[l];
    pb.saturated = l == 0 ? &saturated : nullptr;
    if (l == options.levels - 1) {
      // Offset from the mean difference at the initial plane, so gain starts near 1.
      Accumulation a0 = accumulate(pb, samples, theta);
      if (a0.n > 0) theta[6] = -a0.g[6] / a0.H(6, 6);
    }

    double lambda = 1e-4;
    Accumulation acc = accumulate(pb, samples, theta);
    if (acc.n < 30) return fail("too few label pixels map into the right image");
    const double level_scale = right_pyr[l].scale;
    for (int it = 0; it < options.max_iterations; ++it) {
      ++out.iterations;
      Mat7 A = acc.H;
      Vec7 rhs = -acc.g;
      if (!options.estimate_gain_gradient) {
        for (int i = 4; i <= 5; ++i) {
          A.row(i).setZero();
          A.col(i).setZero();
          A(i, i) = 1;
          rhs[i] = 0;
        }
      }
      A.diagonal() *= (1 + lambda);
      A.diagonal().array() += 1e-9;
      const Vec7 delta = A.ldlt().solve(rhs);
      if (!delta.allFinite()) return fail("singular normal equations");
      // Step size at the corners in full-resolution pixels of disparity; small steps end the
      // level (coarse levels only need to bring the finest one into its basin).
      double motion = 0;
      for (const auto& c : corners_norm)
        motion = std::max(motion, std::abs(delta[0] * c.x + delta[1] * c.y + delta[2]));
      const bool converged = motion < (l == 0 ? 2e-3 : 0.02 * level_scale);
      const Vec7 trial = theta + delta;
      const Accumulation next = accumulate(pb, samples, trial);
      const double cost_now = acc.cost / std::max(1, acc.n);
      const double cost_next = next.cost / std::max(1, next.n);
      if (next.n >= 30 && cost_next <= cost_now) {
        theta = trial;
        acc = next;
        lambda = std::max(1e-7, lambda * 0.3);
      } else {
        lambda *= 10;
        if (lambda > 1e3) break;
      }
      if (converged) break;
    }
    if (l == 0) {
      final_H = acc.H;
      final_sigma2 = acc.weighted_ss / std::max(1.0, acc.weight_sum - kParams);
      out.samples = acc.n;
      out.pixels = (quarter ? 4 : every_other ? 2 : 1) * acc.n;  // pixels a sample stands for
      out.rms_grey = std::sqrt(acc.weighted_ss / std::max(1e-9, acc.weight_sum));
    }
  }
  if (out.pixels == 0) return fail("label region has no pixels at full resolution");

  const cv::Vec3d abc(theta[0] / pb.fb, theta[1] / pb.fb, theta[2] / pb.fb);
  out.gain = theta[3];
  out.offset = theta[6];
  for (const auto& c : corners_norm)
    if (!(abc[0] * c.x + abc[1] * c.y + abc[2] > 0))
      return fail("refined plane passes behind the camera at a corner");
  const PlaneInLeft refined = plane_from_abc(abc);
  const double z0 = 1.0 / (abc0[0] * centre_norm.x + abc0[1] * centre_norm.y + abc0[2]);
  const double z1 = 1.0 / (abc[0] * centre_norm.x + abc[1] * centre_norm.y + abc[2]);
  const double ray_len =
      std::sqrt(1 + centre_norm.x * centre_norm.x + centre_norm.y * centre_norm.y);
  out.depth_change_mm = (z1 - z0) * ray_len;
  const double normal_change_deg =
      std::acos(std::clamp(refined.normal.dot(initial.normal), -1.0, 1.0)) * 180.0 / CV_PI;
  {
    const Mat7 cov = final_sigma2 * final_H.inverse();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) out.plane_covariance(i, j) = cov(i, j) / (pb.fb * pb.fb);
  }
  if (out.pixels < options.min_pixels)
    return fail("only " + std::to_string(out.pixels) + " pixels (photometric_refiner.min_pixels)");
  if (std::abs(out.depth_change_mm) > options.max_depth_change_mm)
    return fail("depth moved " + std::to_string(out.depth_change_mm) +
                " mm (photometric_refiner.max_depth_change_mm)");
  if (normal_change_deg > options.max_normal_change_deg)
    return fail("normal turned " + std::to_string(normal_change_deg) +
                " deg (photometric_refiner.max_normal_change_deg)");
  if (out.rms_grey > options.max_rms_grey)
    return fail("rms " + std::to_string(out.rms_grey) + " grey (photometric_refiner.max_rms_grey)");
  if (left_spread > 0 && out.rms_grey > options.max_rms_fraction * left_spread)
    return fail("rms " + std::to_string(out.rms_grey) + " grey is over " +
                std::to_string(options.max_rms_fraction) + " of the patch spread " +
                std::to_string(left_spread) + " (photometric_refiner.max_rms_fraction)");
  out.plane = refined;
  out.ok = true;
  out.message = "ok";
  return out;
}

}  // namespace labelpose
