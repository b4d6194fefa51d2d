// SPDX-License-Identifier: Apache-2.0
// Stereo rig calibration from chessboard pairs: corner detection, per-camera then stereo solve.
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/result.hpp"
#include "pipeline/stereo_calibration.hpp"

namespace labelpose {

/// A planar chessboard: inner-corner counts and the square size. Board frame: origin at the
/// first inner corner, x along a row (cols), y down the columns, z into the board; mm.
struct ChessboardSpec {
  cv::Size inner_corners{9, 6};  ///< COLS x ROWS inner corners (`--board 9x6`)
  double square_mm = 0;          ///< `--square-mm`
  [[nodiscard]] Status validate() const;
  /// Corner positions in the board frame (z = 0), row-major as the detector returns them.
  [[nodiscard]] std::vector<cv::Point3f> object_points_mm() const;
};

/// Parses "COLSxROWS" (e.g. "9x6").
Result<cv::Size> parse_board_size(std::string_view text);

struct CornerDetectionOptions {
  /// cornerSubPix half window; 0 picks it from the corner spacing (0.35 of the smallest
  /// distance between neighbours, clamped to [2, 15]) so it never straddles two corners.
  int subpix_half_window_px = 0;
  bool use_sector_based = false;  ///< findChessboardCornersSB instead of the classic detector
  [[nodiscard]] Status validate() const;
};

/// Inner corners (px, row-major) in an 8-bit grey or BGR image, or nullopt when the whole board
/// is not found.
std::optional<std::vector<cv::Point2f>> detect_chessboard(const cv::Mat& image,
                                                          const cv::Size& inner_corners,
                                                          const CornerDetectionOptions& options);

/// The lens model fitted per camera. More coefficients than the views support overfit: with
/// ~13 views of one board kRadialTangential is the default.
enum class DistortionModel {
  kRadial2,           ///< k1 k2
  kRadialTangential,  ///< k1 k2 p1 p2
  kRadial3,           ///< k1 k2 p1 p2 k3
  kRational,          ///< k1..k6 p1 p2
};
Result<DistortionModel> parse_distortion_model(std::string_view name);  ///< "k1k2", "k1k2p1p2", ...
const char* to_string(DistortionModel model);

struct StereoCalibrationOptions {
  DistortionModel distortion = DistortionModel::kRadialTangential;
  /// After both cameras are calibrated alone, refine everything jointly (stereoCalibrate with
  /// CALIB_USE_INTRINSIC_GUESS); false keeps the per-camera intrinsics (CALIB_FIX_INTRINSIC).
  bool joint_refinement = true;
  /// A view is an outlier when its stereo RMS exceeds outlier_factor x the median view RMS and
  /// outlier_min_px.
  double outlier_factor = 2.0;
  double outlier_min_px = 0.3;
  bool drop_outliers = false;  ///< drop flagged views once and recalibrate
  int min_pairs = 3;
  [[nodiscard]] Status validate() const;
};

/// The corners seen in one stereo pair (same order as ChessboardSpec::object_points_mm()).
struct PairCorners {
  std::string name;
  std::vector<cv::Point2f> left_px;
  std::vector<cv::Point2f> right_px;
};

struct CalibrationViewReport {
  std::string name;
  double rms_left_px = 0;   ///< stereo solve, left image
  double rms_right_px = 0;  ///< stereo solve, right image
  double rms_px = 0;        ///< both images
  double epipolar_px = 0;   ///< mean symmetric epipolar distance of this view's corners
  bool outlier = false;
  bool dropped = false;  ///< excluded from the final solve
};

/// Starts as "failure: not run"; calibrate_stereo_rig replaces it.
struct StereoCalibrationReport {
  bool success = false;
  std::string message = "failure: not run";
  StereoCalibration calibration;
  int pairs_used = 0;
  double rms_px = 0;            ///< stereo RMS reprojection error over all used views
  double mono_rms_left_px = 0;  ///< per-camera calibration RMS
  double mono_rms_right_px = 0;
  double epipolar_mean_px = 0;       ///< symmetric epipolar distance, from the written calibration
  double rectified_row_mean_px = 0;  ///< mean |y_left - y_right| after rectification
  double baseline_mm = 0;
  double baseline_squares = 0;
  std::vector<CalibrationViewReport> views;  ///< every input pair, in input order
};

/// Calibrates both cameras from the pairs, then the right_from_left extrinsics. T comes out in
/// the unit of board.square_mm (mm).
StereoCalibrationReport calibrate_stereo_rig(const std::vector<PairCorners>& pairs,
                                             const cv::Size& image_size,
                                             const ChessboardSpec& board,
                                             const StereoCalibrationOptions& options);

struct EpipolarError {
  double mean_px = 0;  ///< mean over points of (d(x_r, F x_l) + d(x_l, F^T x_r)) / 2
  double max_px = 0;
};

/// Undistorts the corners with the calibration's intrinsics and measures them against the
/// epipolar geometry of its M1 M2 R T: what a calibration file is worth, whatever solver made it.
EpipolarError symmetric_epipolar_error(const StereoCalibration& calib,
                                       const std::vector<cv::Point2f>& left_px,
                                       const std::vector<cv::Point2f>& right_px);

/// Mean |y_left - y_right| (px) of the corners after stereoRectify with this calibration.
double rectified_row_error_px(const StereoCalibration& calib, const cv::Size& image_size,
                              const std::vector<cv::Point2f>& left_px,
                              const std::vector<cv::Point2f>& right_px);

}  // namespace labelpose
