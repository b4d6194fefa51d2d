// SPDX-License-Identifier: Apache-2.0
// Drawing the pipeline result over both images.
#include "pipeline/annotate.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

namespace labelpose {
namespace {

cv::Mat to_bgr(const cv::Mat& img) {
  cv::Mat out;
  if (img.channels() == 1) {
    cv::cvtColor(img, out, cv::COLOR_GRAY2BGR);
  } else if (img.channels() == 4) {
    cv::cvtColor(img, out, cv::COLOR_BGRA2BGR);
  } else {
    out = img.clone();
  }
  if (out.depth() != CV_8U) out.convertTo(out, CV_8U);
  return out;
}

// Projects points of the left camera frame into the left (right=false) or right image.
std::vector<cv::Point2d> project(const std::vector<cv::Point3d>& pts_in_left,
                                 const StereoCalibration& c, bool right) {
  std::vector<cv::Point2d> px;
  cv::Vec3d rvec(0, 0, 0), tvec(0, 0, 0);
  if (right) {
    cv::Rodrigues(cv::Mat(c.R), rvec);
    tvec = c.T;
  }
  cv::projectPoints(pts_in_left, rvec, tvec, right ? c.M2 : c.M1, right ? c.D2 : c.D1, px);
  return px;
}

cv::Point shifted(const cv::Point2d& p, int dx) { return {cvRound(p.x) + dx, cvRound(p.y)}; }

}  // namespace

cv::Mat annotate(const cv::Mat& left, const cv::Mat& right, const PipelineResult& result,
                 const StereoCalibration& calib) {
  const cv::Mat l = to_bgr(left), r = to_bgr(right);
  if (l.empty() || r.empty()) return {};
  cv::Mat canvas(std::max(l.rows, r.rows), l.cols + r.cols, CV_8UC3, cv::Scalar::all(0));
  l.copyTo(canvas(cv::Rect(0, 0, l.cols, l.rows)));
  r.copyTo(canvas(cv::Rect(l.cols, 0, r.cols, r.rows)));
  const int dx = l.cols;
  const double scale = std::max(0.5, l.cols / 1280.0);
  for (size_t i = 0; i < result.labels.size(); ++i) {
    const LabelPose& p = result.labels[i];
    const bool best = static_cast<int>(i) == result.best;
    const cv::Scalar outline = best ? cv::Scalar(0, 255, 255) : cv::Scalar(0, 200, 0);
    for (int side = 0; side < 2; ++side) {
      const auto& c = side == 0 ? p.corners_left_px : p.corners_right_px;
      const int off = side == 0 ? 0 : dx;
      for (int k = 0; k < 4; ++k) {
        cv::line(canvas, shifted(c[k], off), shifted(c[(k + 1) % 4], off), outline, best ? 2 : 1,
                 cv::LINE_AA);
      }
      // Axes: a third of the long side, x red, y green, z blue (BGR).
      const double len = std::max(10.0, p.long_side_mm / 3);
      const cv::Vec3d o = p.centroid_mm;
      std::vector<cv::Point3d> axes{cv::Point3d(o), cv::Point3d(o + len * p.x_axis),
                                    cv::Point3d(o + len * p.y_axis),
                                    cv::Point3d(o + len * p.z_axis)};
      const auto px = project(axes, calib, side == 1);
      const cv::Scalar colours[3] = {{0, 0, 255}, {0, 255, 0}, {255, 0, 0}};
      for (int a = 0; a < 3; ++a) {
        cv::arrowedLine(canvas, shifted(px[0], off), shifted(px[a + 1], off), colours[a], 2,
                        cv::LINE_AA, 0, 0.2);
      }
      cv::putText(canvas, std::to_string(i), shifted(c[0], off) + cv::Point(-4, -6),
                  cv::FONT_HERSHEY_SIMPLEX, 0.7 * scale, outline, 2, cv::LINE_AA);
    }
    // Match line between the left and right centroids.
    cv::Point2d cl(0, 0), cr(0, 0);
    for (int k = 0; k < 4; ++k) {
      cl += 0.25 * p.corners_left_px[k];
      cr += 0.25 * p.corners_right_px[k];
    }
    cv::line(canvas, shifted(cl, 0), shifted(cr, dx), cv::Scalar(255, 0, 255), 1, cv::LINE_AA);
  }
  const std::string summary = std::to_string(result.labels.size()) + " labels, " +
                              std::to_string(static_cast<int>(result.timing.total_ms)) + " ms" +
                              (result.ok ? "" : "  [" + result.message + "]");
  cv::putText(canvas, summary, cv::Point(10, static_cast<int>(30 * scale)),
              cv::FONT_HERSHEY_SIMPLEX, 0.8 * scale, cv::Scalar(0, 255, 255), 2, cv::LINE_AA);
  return canvas;
}

}  // namespace labelpose
