// SPDX-License-Identifier: Apache-2.0
// Reading the small opencv-matrix entries of our files (calibration, robot_from_cam) safely.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "pipeline/result.hpp"

namespace labelpose {

/// Reads the opencv-matrix `node` (key `key`, for messages) into `out`. Its rows and cols must be
/// 1..max_side: OpenCV would otherwise allocate whatever the file claims before it checks the
/// data (a file saying 100000 x 100000 asked for 80 GB; found by tests/fuzz/fuzz_calibration).
/// Errors: "KEY: not an opencv-matrix", "KEY: rows must be 1..N", OpenCV's own message.
Status read_small_matrix(const cv::FileNode& node, const std::string& key, int max_side,
                         cv::Mat& out);

}  // namespace labelpose
