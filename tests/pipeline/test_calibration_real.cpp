// SPDX-License-Identifier: Apache-2.0
// Calibration of a real rig (OpenCV's 13 stereo pairs of a 9x6 board), judged from the file
// written, not from what the solver returned.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "pipeline/calib_check.hpp"
#include "pipeline/calib_pairs.hpp"
#include "pipeline/chessboard_calibration.hpp"

namespace {

const std::string kData = LABELPOSE_SHARED_DIR "/data/opencv-stereo-calib";

// The pipeline links no image codec; the command line passes the files driver's reader.
cv::Mat read_gray(const std::string& path, std::string& why) {
  why.clear();
  return cv::imread(path, cv::IMREAD_GRAYSCALE);
}

}  // namespace

TEST_CASE("calibration of the real OpenCV stereo pairs meets the issue's aim") {
  // Measured with the defaults (k1k2p1p2, joint refinement, auto cornerSubPix window):
  // RMS 0.195 px, symmetric epipolar distance 0.103 px, baseline 3.327 squares.
  // The issue aims at RMS <= 0.45 px, epipolar <= 0.15 px, baseline 3.34 squares; the bounds
  // below sit a small margin above what we measure.
  REQUIRE(std::filesystem::is_directory(kData));
  const cv::Size board_size(9, 6);
  auto pairs = labelpose::find_board_pairs(kData + "/left*.jpg", kData + "/right*.jpg", board_size,
                                           {}, {}, read_gray);
  REQUIRE(pairs.ok());
  CHECK(pairs->pairs.size() == 13);
  CHECK(pairs->found_count() == 13);
  const labelpose::ChessboardSpec board{board_size, 1.0};  // unit squares: T in squares
  const auto report =
      labelpose::calibrate_stereo_rig(pairs->found_corners(), pairs->image_size, board, {});
  REQUIRE(report.success);
  CHECK(report.pairs_used == 13);
  CHECK(report.rms_px < 0.22);

  const auto dir = std::filesystem::temp_directory_path() /
                   ("labelpose_calib_real_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = (dir / "calib.yaml").string();
  REQUIRE(labelpose::save_stereo_calibration(report.calibration, path).ok());
  auto loaded = labelpose::load_stereo_calibration(path);
  std::filesystem::remove_all(dir);
  REQUIRE(loaded.ok());
  CHECK(loaded->image_width == 640);
  CHECK(loaded->image_height == 480);

  std::vector<cv::Point2f> left, right;
  for (const auto& p : pairs->found_corners()) {
    left.insert(left.end(), p.left_px.begin(), p.left_px.end());
    right.insert(right.end(), p.right_px.begin(), p.right_px.end());
  }
  const auto epi = labelpose::symmetric_epipolar_error(*loaded, left, right);
  INFO("epipolar from the file " << epi.mean_px << " px, baseline " << loaded->baseline_mm()
                                 << " squares, rms " << report.rms_px);
  CHECK(epi.mean_px < 0.12);
  CHECK(loaded->baseline_mm() == Approx(3.34).margin(0.02));
  // The board is level with the baseline: the right camera sits along -x of T.
  CHECK(loaded->T[0] < 0);
  CHECK(labelpose::rectified_row_error_px(*loaded, pairs->image_size, left, right) < 0.12);

  // A board pair of the set seen through the calibration: square size back to 1 square.
  const auto p0 = pairs->found_corners().front();
  auto check =
      labelpose::check_calibration(*loaded, board, pairs->image_size, p0.left_px, p0.right_px, {});
  REQUIRE(check.ok());
  CHECK(check->pass);
  CHECK(std::abs(check->scale_error_pct) < 0.5);
}

TEST_CASE("a corrupted view of the real pairs is flagged, and dropping it recalibrates") {
  // With the defaults no view of this set is an outlier (worst 0.28 px against a median of
  // 0.19 px), so one view is corrupted by 1 px of corner noise in the right image.
  const cv::Size board_size(9, 6);
  auto pairs = labelpose::find_board_pairs(kData + "/left*.jpg", kData + "/right*.jpg", board_size,
                                           {}, {}, read_gray);
  REQUIRE(pairs.ok());
  const labelpose::ChessboardSpec board{board_size, 1.0};
  auto corners = pairs->found_corners();
  labelpose::StereoCalibrationOptions options;
  const auto clean = labelpose::calibrate_stereo_rig(corners, pairs->image_size, board, options);
  REQUIRE(clean.success);
  for (const auto& v : clean.views) CHECK_FALSE(v.outlier);

  cv::RNG rng(5);
  for (auto& p : corners[4].right_px) {
    p += cv::Point2f(static_cast<float>(rng.gaussian(0.7)), static_cast<float>(rng.gaussian(0.7)));
  }
  const auto flagged = labelpose::calibrate_stereo_rig(corners, pairs->image_size, board, options);
  REQUIRE(flagged.success);
  for (size_t i = 0; i < flagged.views.size(); ++i) {
    INFO(flagged.views[i].name << " rms " << flagged.views[i].rms_px);
    CHECK(flagged.views[i].outlier == (i == 4));
    CHECK_FALSE(flagged.views[i].dropped);
  }
  options.drop_outliers = true;
  const auto dropped = labelpose::calibrate_stereo_rig(corners, pairs->image_size, board, options);
  REQUIRE(dropped.success);
  CHECK(dropped.pairs_used == 12);
  CHECK(dropped.views[4].dropped);
  CHECK(dropped.rms_px < flagged.rms_px);
  CHECK(dropped.epipolar_mean_px < flagged.epipolar_mean_px);
}
