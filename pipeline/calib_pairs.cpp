// SPDX-License-Identifier: Apache-2.0
// Reading board pairs: one image at a time so a long capture set never sits in memory at once.
#include "pipeline/calib_pairs.hpp"

#include <algorithm>
#include <filesystem>

namespace labelpose {

std::vector<std::string> expand_glob(const std::string& pattern) {
  std::vector<std::string> out;
  if (pattern.find_first_of("*?[") == std::string::npos) {
    if (std::filesystem::exists(pattern)) out.push_back(pattern);
    return out;
  }
  std::vector<cv::String> found;
  try {
    cv::glob(pattern, found, false);
  } catch (const cv::Exception&) {
    return out;  // cv::glob throws when the directory part does not exist
  }
  out.assign(found.begin(), found.end());
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<PairCorners> BoardPairs::found_corners() const {
  std::vector<PairCorners> out;
  for (const auto& p : pairs) {
    if (p.found) out.push_back(p.corners);
  }
  return out;
}

int BoardPairs::found_count() const {
  return static_cast<int>(
      std::count_if(pairs.begin(), pairs.end(), [](auto& p) { return p.found; }));
}

Result<BoardPairs> find_board_pairs(const std::string& left_glob, const std::string& right_glob,
                                    const cv::Size& inner_corners,
                                    const CornerDetectionOptions& detection,
                                    const std::function<void(int, int, const BoardPair&)>& progress,
                                    const GrayImageReader& read) {
  std::string why;
  const auto lefts = expand_glob(left_glob);
  const auto rights = expand_glob(right_glob);
  if (lefts.empty()) return Error{"--left '" + left_glob + "' matches no file"};
  if (rights.empty()) return Error{"--right '" + right_glob + "' matches no file"};
  if (lefts.size() != rights.size()) {
    return Error{"--left matches " + std::to_string(lefts.size()) + " files but --right matches " +
                 std::to_string(rights.size()) + "; pairs are formed in sorted order"};
  }
  BoardPairs out;
  const int n = static_cast<int>(lefts.size());
  for (int i = 0; i < n; ++i) {
    BoardPair p;
    p.left_path = lefts[static_cast<size_t>(i)];
    p.right_path = rights[static_cast<size_t>(i)];
    p.corners.name = std::filesystem::path(p.left_path).filename().string();
    const cv::Mat left = read(p.left_path, why);
    if (left.empty())
      return Error{p.left_path + ": cannot read image" + (why.empty() ? "" : ": " + why)};
    const cv::Mat right = read(p.right_path, why);
    if (right.empty())
      return Error{p.right_path + ": cannot read image" + (why.empty() ? "" : ": " + why)};
    if (left.size() != right.size()) {
      return Error{p.right_path + ": image size " + std::to_string(right.cols) + "x" +
                   std::to_string(right.rows) + " differs from its left image's " +
                   std::to_string(left.cols) + "x" + std::to_string(left.rows)};
    }
    if (i == 0) {
      out.image_size = left.size();
    } else if (left.size() != out.image_size) {
      return Error{p.left_path + ": image size " + std::to_string(left.cols) + "x" +
                   std::to_string(left.rows) + " differs from the first pair's " +
                   std::to_string(out.image_size.width) + "x" +
                   std::to_string(out.image_size.height)};
    }
    auto l = detect_chessboard(left, inner_corners, detection);
    auto r = detect_chessboard(right, inner_corners, detection);
    if (l && r) {
      p.found = true;
      p.corners.left_px = std::move(*l);
      p.corners.right_px = std::move(*r);
    } else {
      p.skipped_reason = !l && !r ? "board not found in either image"
                         : !l     ? "board not found in the left image"
                                  : "board not found in the right image";
    }
    if (progress) progress(i, n, p);
    out.pairs.push_back(std::move(p));
  }
  return out;
}

}  // namespace labelpose
