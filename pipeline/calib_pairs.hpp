// SPDX-License-Identifier: Apache-2.0
// Loading chessboard image pairs from two globs and finding the board in each (calibrate, handeye).
#pragma once

#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pipeline/chessboard_calibration.hpp"
#include "pipeline/result.hpp"

namespace labelpose {

struct BoardPair {
  std::string left_path;
  std::string right_path;
  bool found = false;          ///< board found in both images
  std::string skipped_reason;  ///< when !found: which side failed
  PairCorners corners;         ///< name = left file name; corners filled when found
};

struct BoardPairs {
  cv::Size image_size;
  std::vector<BoardPair> pairs;  ///< in sorted glob order, found or not
  [[nodiscard]] std::vector<PairCorners> found_corners() const;
  [[nodiscard]] int found_count() const;
};

/// Reads one image file as 8-bit gray, or returns an empty Mat with the reason in `why`.
using GrayImageReader = std::function<cv::Mat(const std::string& path, std::string& why)>;

/// Expands both globs (sorted; the i-th left goes with the i-th right), reads every image and
/// detects the board. Errors: a glob matching nothing, different counts, an unreadable image,
/// images of different sizes. `progress` (may be empty) is called once per pair, after it.
/// `read` reads each image (the pipeline links no image codec); the command line passes the
/// files driver's, which checks the header's size before decoding.
Result<BoardPairs> find_board_pairs(
    const std::string& left_glob, const std::string& right_glob, const cv::Size& inner_corners,
    const CornerDetectionOptions& detection,
    const std::function<void(int index, int count, const BoardPair&)>& progress,
    const GrayImageReader& read);

/// Expands a glob into sorted file paths (a plain path matches itself).
std::vector<std::string> expand_glob(const std::string& pattern);

}  // namespace labelpose
