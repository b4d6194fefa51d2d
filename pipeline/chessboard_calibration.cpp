// SPDX-License-Identifier: Apache-2.0
// Stereo calibration on OpenCV's calib3d: per-camera calibrateCamera, then stereoCalibrate.
#include "pipeline/chessboard_calibration.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace labelpose {
namespace {

int distortion_flags(DistortionModel model) {
  switch (model) {
    case DistortionModel::kRadial2:
      return cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_FIX_K3;
    case DistortionModel::kRadialTangential:
      return cv::CALIB_FIX_K3;
    case DistortionModel::kRadial3:
      return 0;
    case DistortionModel::kRational:
      return cv::CALIB_RATIONAL_MODEL;
  }
  return 0;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// Distance of point p to the line l (a x + b y + c = 0).
double line_distance(const cv::Vec3d& l, const cv::Point2d& p) {
  return std::abs(l[0] * p.x + l[1] * p.y + l[2]) / std::hypot(l[0], l[1]);
}

std::vector<cv::Point2d> undistort_px(const std::vector<cv::Point2f>& px, const cv::Matx33d& M,
                                      const cv::Mat& D,
                                      const cv::Matx33d& rect = cv::Matx33d::eye(),
                                      const cv::Mat& P = cv::Mat()) {
  std::vector<cv::Point2d> out;
  if (px.empty()) return out;
  std::vector<cv::Point2d> in(px.begin(), px.end());
  cv::undistortPoints(in, out, M, D, rect, P.empty() ? cv::Mat(M) : P);
  return out;
}

struct SolveResult {
  StereoCalibration calib;
  double rms_px = 0, mono_left_px = 0, mono_right_px = 0;
  cv::Mat per_view;  // N x 2 (left, right) stereo RMS
};

SolveResult solve(const std::vector<const PairCorners*>& pairs, const cv::Size& size,
                  const ChessboardSpec& board, const StereoCalibrationOptions& options) {
  const auto object = board.object_points_mm();
  std::vector<std::vector<cv::Point3f>> objects(pairs.size(), object);
  std::vector<std::vector<cv::Point2f>> left, right;
  for (const auto* p : pairs) {
    left.push_back(p->left_px);
    right.push_back(p->right_px);
  }
  const int flags = distortion_flags(options.distortion);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-12);
  SolveResult r;
  cv::Mat M1, D1, M2, D2, rvecs, tvecs;
  r.mono_left_px = cv::calibrateCamera(objects, left, size, M1, D1, rvecs, tvecs, flags, criteria);
  r.mono_right_px =
      cv::calibrateCamera(objects, right, size, M2, D2, rvecs, tvecs, flags, criteria);
  cv::Mat R, T, E, F;
  const int stereo_flags =
      flags | (options.joint_refinement ? cv::CALIB_USE_INTRINSIC_GUESS : cv::CALIB_FIX_INTRINSIC);
  r.rms_px = cv::stereoCalibrate(objects, left, right, M1, D1, M2, D2, size, R, T, E, F, r.per_view,
                                 stereo_flags, criteria);
  r.calib.M1 = cv::Matx33d(M1);
  r.calib.M2 = cv::Matx33d(M2);
  D1.convertTo(r.calib.D1, CV_64F);
  D2.convertTo(r.calib.D2, CV_64F);
  r.calib.D1 = r.calib.D1.reshape(1, 1);
  r.calib.D2 = r.calib.D2.reshape(1, 1);
  r.calib.R = cv::Matx33d(R);
  r.calib.T = cv::Vec3d(T.at<double>(0), T.at<double>(1), T.at<double>(2));
  r.calib.image_width = size.width;
  r.calib.image_height = size.height;
  return r;
}

}  // namespace

Status ChessboardSpec::validate() const {
  if (inner_corners.width < 2 || inner_corners.height < 2) {
    return Status::Fail("board: needs at least 2x2 inner corners");
  }
  if (inner_corners.width == inner_corners.height) {
    // A square board's corner order is ambiguous under a 90 degree turn.
    return Status::Fail("board: COLS and ROWS must differ (a square board has no orientation)");
  }
  if (!(square_mm > 0) || !std::isfinite(square_mm)) {
    return Status::Fail("square-mm: must be a positive number of millimetres");
  }
  return Status::Ok();
}

std::vector<cv::Point3f> ChessboardSpec::object_points_mm() const {
  std::vector<cv::Point3f> pts;
  for (int r = 0; r < inner_corners.height; ++r) {
    for (int c = 0; c < inner_corners.width; ++c) {
      pts.emplace_back(static_cast<float>(c * square_mm), static_cast<float>(r * square_mm), 0.f);
    }
  }
  return pts;
}

Result<cv::Size> parse_board_size(std::string_view text) {
  const auto x = text.find_first_of("xX");
  int cols = 0, rows = 0;
  if (x != std::string_view::npos) {
    auto a = std::from_chars(text.data(), text.data() + x, cols);
    auto b = std::from_chars(text.data() + x + 1, text.data() + text.size(), rows);
    if (a.ec == std::errc() && a.ptr == text.data() + x && b.ec == std::errc() &&
        b.ptr == text.data() + text.size() && cols > 1 && rows > 1) {
      return cv::Size(cols, rows);
    }
  }
  return Error{"board: expected COLSxROWS inner corners (e.g. 9x6), got '" + std::string(text) +
               "'"};
}

Status CornerDetectionOptions::validate() const {
  if (subpix_half_window_px < 0 || subpix_half_window_px > 30) {
    return Status::Fail("subpix_half_window_px: must be 0 (auto) or 1..30");
  }
  return Status::Ok();
}

std::optional<std::vector<cv::Point2f>> detect_chessboard(const cv::Mat& image,
                                                          const cv::Size& inner_corners,
                                                          const CornerDetectionOptions& options) {
  if (image.empty()) return std::nullopt;
  cv::Mat gray;
  if (image.channels() == 1) {
    gray = image;
  } else {
    cv::cvtColor(image, gray, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  }
  if (gray.depth() != CV_8U) gray.convertTo(gray, CV_8U);
  std::vector<cv::Point2f> corners;
  if (options.use_sector_based) {
    if (!cv::findChessboardCornersSB(gray, inner_corners, corners,
                                     cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY)) {
      return std::nullopt;
    }
    return corners;
  }
  if (!cv::findChessboardCorners(gray, inner_corners, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    return std::nullopt;
  }
  int half = options.subpix_half_window_px;
  if (half == 0) {
    double spacing = 1e9;
    for (int r = 0; r < inner_corners.height; ++r) {
      for (int c = 0; c < inner_corners.width; ++c) {
        const auto& p = corners[static_cast<size_t>(r * inner_corners.width + c)];
        if (c + 1 < inner_corners.width) {
          spacing = std::min(
              spacing, cv::norm(p - corners[static_cast<size_t>(r * inner_corners.width + c + 1)]));
        }
        if (r + 1 < inner_corners.height) {
          spacing = std::min(
              spacing,
              cv::norm(p - corners[static_cast<size_t>((r + 1) * inner_corners.width + c)]));
        }
      }
    }
    half = std::clamp(static_cast<int>(0.35 * spacing), 2, 15);
  }
  cv::cornerSubPix(gray, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-4));
  return corners;
}

Result<DistortionModel> parse_distortion_model(std::string_view name) {
  for (auto m : {DistortionModel::kRadial2, DistortionModel::kRadialTangential,
                 DistortionModel::kRadial3, DistortionModel::kRational}) {
    if (name == to_string(m)) return m;
  }
  return Error{"distortion: unknown model '" + std::string(name) +
               "' (expected k1k2, k1k2p1p2, k1k2p1p2k3 or rational)"};
}

const char* to_string(DistortionModel model) {
  switch (model) {
    case DistortionModel::kRadial2:
      return "k1k2";
    case DistortionModel::kRadialTangential:
      return "k1k2p1p2";
    case DistortionModel::kRadial3:
      return "k1k2p1p2k3";
    case DistortionModel::kRational:
      return "rational";
  }
  return "?";
}

Status StereoCalibrationOptions::validate() const {
  if (!(outlier_factor > 1.0)) return Status::Fail("outlier_factor: must be > 1");
  if (!(outlier_min_px >= 0)) return Status::Fail("outlier_min_px: must be >= 0");
  if (min_pairs < 3) return Status::Fail("min_pairs: at least 3 pairs are needed");
  return Status::Ok();
}

EpipolarError symmetric_epipolar_error(const StereoCalibration& calib,
                                       const std::vector<cv::Point2f>& left_px,
                                       const std::vector<cv::Point2f>& right_px) {
  EpipolarError e;
  if (left_px.empty() || left_px.size() != right_px.size()) return e;
  const auto l = undistort_px(left_px, calib.M1, calib.D1);
  const auto r = undistort_px(right_px, calib.M2, calib.D2);
  const cv::Matx33d F = calib.fundamental();
  double sum = 0;
  for (size_t i = 0; i < l.size(); ++i) {
    const cv::Vec3d xl(l[i].x, l[i].y, 1), xr(r[i].x, r[i].y, 1);
    const double d = 0.5 * (line_distance(F * xl, r[i]) + line_distance(F.t() * xr, l[i]));
    sum += d;
    e.max_px = std::max(e.max_px, d);
  }
  e.mean_px = sum / static_cast<double>(l.size());
  return e;
}

double rectified_row_error_px(const StereoCalibration& calib, const cv::Size& image_size,
                              const std::vector<cv::Point2f>& left_px,
                              const std::vector<cv::Point2f>& right_px) {
  if (left_px.empty() || left_px.size() != right_px.size()) return 0;
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(calib.M1, calib.D1, calib.M2, calib.D2, image_size, calib.R, calib.T, R1, R2,
                    P1, P2, Q, cv::CALIB_ZERO_DISPARITY, 0);
  const auto l = undistort_px(left_px, calib.M1, calib.D1, cv::Matx33d(R1), P1);
  const auto r = undistort_px(right_px, calib.M2, calib.D2, cv::Matx33d(R2), P2);
  double sum = 0;
  for (size_t i = 0; i < l.size(); ++i) sum += std::abs(l[i].y - r[i].y);
  return sum / static_cast<double>(l.size());
}

StereoCalibrationReport calibrate_stereo_rig(const std::vector<PairCorners>& pairs,
                                             const cv::Size& image_size,
                                             const ChessboardSpec& board,
                                             const StereoCalibrationOptions& options) {
  StereoCalibrationReport report;
  if (auto s = board.validate(); !s) return report.message = s.error(), report;
  if (auto s = options.validate(); !s) return report.message = s.error(), report;
  const size_t n_corners = static_cast<size_t>(board.inner_corners.area());
  for (const auto& p : pairs) {
    if (p.left_px.size() != n_corners || p.right_px.size() != n_corners) {
      report.message = p.name + ": corner count does not match the board";
      return report;
    }
  }
  if (static_cast<int>(pairs.size()) < options.min_pairs) {
    report.message = "only " + std::to_string(pairs.size()) + " usable pairs; at least " +
                     std::to_string(options.min_pairs) + " are needed";
    return report;
  }
  std::vector<const PairCorners*> used;
  for (const auto& p : pairs) used.push_back(&p);
  std::vector<bool> dropped(pairs.size(), false);
  SolveResult r;
  try {
    r = solve(used, image_size, board, options);
    auto flag = [&](const SolveResult& s, const std::vector<const PairCorners*>& in) {
      std::vector<double> rms;
      for (int i = 0; i < s.per_view.rows; ++i) {
        rms.push_back(std::hypot(s.per_view.at<double>(i, 0), s.per_view.at<double>(i, 1)) /
                      std::sqrt(2.0));
      }
      const double threshold =
          std::max(options.outlier_factor * median(rms), options.outlier_min_px);
      std::vector<bool> out(in.size());
      for (size_t i = 0; i < in.size(); ++i) out[i] = rms[i] > threshold;
      return out;
    };
    if (options.drop_outliers) {
      const auto out = flag(r, used);
      std::vector<const PairCorners*> kept;
      for (size_t i = 0; i < used.size(); ++i) {
        if (out[i]) {
          dropped[i] = true;
        } else {
          kept.push_back(used[i]);
        }
      }
      if (kept.size() != used.size() && static_cast<int>(kept.size()) >= options.min_pairs) {
        used = kept;
        r = solve(used, image_size, board, options);
      } else {
        std::fill(dropped.begin(), dropped.end(), false);
      }
    }
  } catch (const cv::Exception& e) {
    report.message = "calibration failed in OpenCV: " + e.msg;
    return report;
  }
  report.calibration = r.calib;
  if (auto s = validate(r.calib); !s) {
    report.message = "calibration came out invalid: " + s.error();
    return report;
  }
  report.pairs_used = static_cast<int>(used.size());
  report.rms_px = r.rms_px;
  report.mono_rms_left_px = r.mono_left_px;
  report.mono_rms_right_px = r.mono_right_px;
  report.baseline_mm = r.calib.baseline_mm();
  report.baseline_squares = report.baseline_mm / board.square_mm;

  // Per-view figures for every input pair (dropped ones too), measured against the final file.
  std::vector<cv::Point2f> all_left, all_right;
  const auto object = board.object_points_mm();
  std::vector<double> view_rms;
  for (size_t i = 0; i < pairs.size(); ++i) {
    CalibrationViewReport v;
    v.name = pairs[i].name;
    v.dropped = dropped[i];
    // Reprojection through the final calibration with the board pose fitted to each camera:
    // comparable across used and dropped views.
    auto rms = [&](const std::vector<cv::Point2f>& px, const cv::Matx33d& M, const cv::Mat& D) {
      cv::Mat rvec, tvec;
      cv::solvePnP(object, px, M, D, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE);
      std::vector<cv::Point2f> proj;
      cv::projectPoints(object, rvec, tvec, M, D, proj);
      double s = 0;
      for (size_t k = 0; k < px.size(); ++k) s += std::pow(cv::norm(px[k] - proj[k]), 2);
      return std::sqrt(s / static_cast<double>(px.size()));
    };
    v.rms_left_px = rms(pairs[i].left_px, r.calib.M1, r.calib.D1);
    v.rms_right_px = rms(pairs[i].right_px, r.calib.M2, r.calib.D2);
    v.epipolar_px = symmetric_epipolar_error(r.calib, pairs[i].left_px, pairs[i].right_px).mean_px;
    report.views.push_back(v);
    if (!v.dropped) {
      all_left.insert(all_left.end(), pairs[i].left_px.begin(), pairs[i].left_px.end());
      all_right.insert(all_right.end(), pairs[i].right_px.begin(), pairs[i].right_px.end());
    }
  }
  // The stereo solve's own per-view RMS (both cameras, common board pose) decides outliers.
  for (size_t i = 0, k = 0; i < pairs.size(); ++i) {
    auto& v = report.views[i];
    if (v.dropped) {
      v.rms_px = std::hypot(v.rms_left_px, v.rms_right_px) / std::sqrt(2.0);
    } else {
      v.rms_px = std::hypot(r.per_view.at<double>(static_cast<int>(k), 0),
                            r.per_view.at<double>(static_cast<int>(k), 1)) /
                 std::sqrt(2.0);
      ++k;
    }
    if (!v.dropped) view_rms.push_back(v.rms_px);
  }
  const double threshold =
      std::max(options.outlier_factor * median(view_rms), options.outlier_min_px);
  for (auto& v : report.views) v.outlier = v.dropped || v.rms_px > threshold;

  report.epipolar_mean_px = symmetric_epipolar_error(r.calib, all_left, all_right).mean_px;
  report.rectified_row_mean_px = rectified_row_error_px(r.calib, image_size, all_left, all_right);
  report.success = true;
  report.message = "ok";
  return report;
}

}  // namespace labelpose
