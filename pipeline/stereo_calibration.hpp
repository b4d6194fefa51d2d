// SPDX-License-Identifier: Apache-2.0
// The stereo rig calibration: intrinsics of both cameras and the right-from-left rigid transform.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "pipeline/result.hpp"

namespace labelpose {

/// Calibration of a two-camera rig, in the key names of OpenCV's stereo_calib sample.
/// Points map as  x_in_right = R * x_in_left + T  (T in millimetres).
struct StereoCalibration {
  cv::Matx33d M1 = cv::Matx33d::eye();  ///< left camera matrix (px)
  cv::Mat D1 =
      cv::Mat::zeros(1, 5, CV_64F);     ///< left distortion, OpenCV model (1xN, N in 4,5,8,12,14)
  cv::Matx33d M2 = cv::Matx33d::eye();  ///< right camera matrix (px)
  cv::Mat D2 = cv::Mat::zeros(1, 5, CV_64F);  ///< right distortion
  cv::Matx33d R = cv::Matx33d::eye();         ///< right_from_left rotation
  cv::Vec3d T{0, 0, 0};                       ///< right_from_left translation (mm)
  int image_width = 0;                        ///< 0 when the file does not say
  int image_height = 0;

  /// Fundamental matrix F with x_right^T F x_left = 0 for undistorted pixel coordinates.
  [[nodiscard]] cv::Matx33d fundamental() const;
  /// Essential matrix [T]x R.
  [[nodiscard]] cv::Matx33d essential() const;
  [[nodiscard]] double baseline_mm() const { return cv::norm(T); }
  /// Left camera centre expressed in the right frame is T; the right camera centre in the left
  /// frame is -R^T T.
  [[nodiscard]] cv::Vec3d right_centre_in_left() const { return -(R.t() * T); }
};

/// Checks shapes, finite values, positive focal lengths, a proper rotation and a non-zero
/// baseline. The message names the offending key.
Status validate(const StereoCalibration& calib);

/// Checks that images of width x height fit the calibration (when it records a size).
Status check_image_size(const StereoCalibration& calib, int width, int height);

/// Reads an OpenCV FileStorage YAML or JSON file (pipeline/storage_file.hpp); validates it. XML
/// is refused. Errors name the file, the line and the key.
Result<StereoCalibration> load_stereo_calibration(const std::string& path);
/// The same for the file's text (e.g. from a fuzzer or a test); `name` is used in messages.
Result<StereoCalibration> parse_stereo_calibration(const std::string& text,
                                                   const std::string& name);

/// Writes the calibration in the same format load_stereo_calibration reads.
Status save_stereo_calibration(const StereoCalibration& calib, const std::string& path);

}  // namespace labelpose
