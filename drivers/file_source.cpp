// SPDX-License-Identifier: Apache-2.0
// FileSource: replays image pairs from globs or a recorded directory, with synthetic timestamps.
#include "drivers/file_source.hpp"

#include <glob.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <utility>

#include "drivers/image_file.hpp"
#include "drivers/json_text.hpp"

namespace labelpose::drivers {

namespace {

// glob(3) because std::filesystem has no pattern matching; sorted so pairing is by name order.
std::string expand_glob(const std::string& pattern, std::vector<std::string>& out) {
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), GLOB_ERR, nullptr, &g);
  if (rc == 0) {
    for (std::size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  }
  ::globfree(&g);
  if (rc != 0 && rc != GLOB_NOMATCH) return "cannot read the directories of '" + pattern + "'";
  std::sort(out.begin(), out.end());
  return "";
}

}  // namespace

std::string FileSourceOptions::validate() const {
  if (!directory.empty()) {
    if (!left.glob.empty() || !right.glob.empty()) {
      return "cameras.directory: give either a directory or left/right globs, not both";
    }
  } else {
    if (left.glob.empty()) return "cameras.left.glob: missing (or set cameras.directory)";
    if (right.glob.empty()) return "cameras.right.glob: missing (or set cameras.directory)";
  }
  if (!(frame_period_ms > 0) || !std::isfinite(frame_period_ms)) {
    return "cameras.frame_period_ms: expected a number > 0";
  }
  return "";
}

FileSource::FileSource(FileSourceOptions options) : options_(std::move(options)) {}

std::string FileSource::open() {
  if (const std::string e = options_.validate(); !e.empty()) return e;
  std::vector<std::string> lefts;
  std::vector<std::string> rights;
  if (!options_.directory.empty()) {
    std::error_code ec;
    if (!std::filesystem::is_directory(options_.directory, ec)) {
      return "cameras.directory: '" + options_.directory + "' is not a readable directory";
    }
    // Recorded pairs are NNNN_left.png / NNNN_right.png; zero-padded names sort by number.
    if (auto e = expand_glob(options_.directory + "/*_left.png", lefts); !e.empty()) return e;
    if (auto e = expand_glob(options_.directory + "/*_right.png", rights); !e.empty()) return e;
    for (std::size_t i = 0; i < std::min(lefts.size(), rights.size()); ++i) {
      const auto stem_l = std::filesystem::path(lefts[i]).filename().string();
      const auto stem_r = std::filesystem::path(rights[i]).filename().string();
      if (stem_l.substr(0, stem_l.size() - 9) != stem_r.substr(0, stem_r.size() - 10)) {
        return "cameras.directory: '" + stem_l + "' has no matching right image (found '" + stem_r +
               "')";
      }
    }
  } else {
    if (auto e = expand_glob(options_.left.glob, lefts); !e.empty()) return e;
    if (auto e = expand_glob(options_.right.glob, rights); !e.empty()) return e;
  }
  const std::string what = options_.directory.empty()
                               ? "'" + options_.left.glob + "' / '" + options_.right.glob + "'"
                               : "'" + options_.directory + "'";
  if (lefts.empty() && rights.empty()) return "cameras: no images match " + what;
  if (lefts.size() != rights.size()) {
    return "cameras: unequal image counts for " + what + ": " + std::to_string(lefts.size()) +
           " left, " + std::to_string(rights.size()) + " right";
  }
  pairs_.clear();
  for (std::size_t i = 0; i < lefts.size(); ++i) pairs_.emplace_back(lefts[i], rights[i]);
  next_ = 0;
  sequence_ = 0;
  failures_left_ = 0;
  state_ = SourceState::kOpen;
  return "";
}

std::string FileSource::start() {
  if (state_ == SourceState::kClosed) return "cameras: start() before open()";
  state_ = SourceState::kStreaming;
  return "";
}

GrabResult FileSource::grab(std::chrono::milliseconds /*timeout*/) {
  if (state_ == SourceState::kClosed || state_ == SourceState::kOpen) {
    return GrabError{GrabErrorCode::kNotStreaming, "files: grab() while not streaming"};
  }
  // Injected loss: the flag file, or a countdown started after fail_after pairs.
  std::error_code ec;
  const bool flag_lost =
      !options_.lost_flag_file.empty() && std::filesystem::exists(options_.lost_flag_file, ec);
  if (flag_lost || failures_left_ > 0) {
    state_ = SourceState::kLost;
    if (failures_left_ > 0 && failures_left_ != UINT64_MAX) --failures_left_;
    return GrabError{GrabErrorCode::kCameraLost,
                     flag_lost
                         ? "files: camera lost (flag file '" + options_.lost_flag_file + "' exists)"
                         : "files: camera lost (injected after " +
                               std::to_string(options_.fail_after) + " pairs)"};
  }
  if (state_ == SourceState::kLost) {
    state_ = SourceState::kStreaming;
    std::lock_guard lock(counters_mutex_);
    ++counters_.reconnects;
  }
  if (next_ >= pairs_.size()) {
    if (!options_.loop) return GrabError{GrabErrorCode::kEndOfData, "files: no more pairs"};
    next_ = 0;
  }
  const auto& [left_path, right_path] = pairs_[next_++];
  const int mode = options_.color ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE;
  StereoFrame frame;
  ImageFilePair images = read_image_file_pair(left_path, right_path, mode);
  if (images.left.empty()) {
    return GrabError{GrabErrorCode::kIo,
                     "files: cannot read image '" + left_path + "': " + images.left_why};
  }
  if (images.right.empty()) {
    return GrabError{GrabErrorCode::kIo,
                     "files: cannot read image '" + right_path + "': " + images.right_why};
  }
  frame.left.image = std::move(images.left);
  frame.right.image = std::move(images.right);
  frame.sequence = ++sequence_;
  frame.left.frame_id = frame.right.frame_id = frame.sequence;
  frame.left.timestamp_ns = frame.right.timestamp_ns = static_cast<std::int64_t>(
      std::llround(static_cast<double>(frame.sequence) * options_.frame_period_ms * 1e6));
  frame.source_name = left_path + " + " + right_path;
  {
    std::lock_guard lock(counters_mutex_);
    ++counters_.pairs;
  }
  if (options_.fail_after > 0 && frame.sequence % options_.fail_after == 0) {
    // The next grabs fail; with fail_count 0 the source stays lost.
    failures_left_ = options_.fail_count == 0 ? UINT64_MAX : options_.fail_count;
  }
  return frame;
}

void FileSource::stop() {
  if (state_ == SourceState::kStreaming || state_ == SourceState::kLost) {
    state_ = SourceState::kOpen;
  }
}

void FileSource::close() {
  pairs_.clear();
  state_ = SourceState::kClosed;
}

SourceState FileSource::state() const { return state_; }

SourceCounters FileSource::counters() const {
  std::lock_guard lock(counters_mutex_);
  return counters_;
}

std::string FileSource::settings_json() const {
  std::ostringstream out;
  out << "{\"driver\":\"files\",\"left_glob\":" << json_string(options_.left.glob)
      << ",\"right_glob\":" << json_string(options_.right.glob)
      << ",\"directory\":" << json_string(options_.directory)
      << ",\"loop\":" << (options_.loop ? "true" : "false") << ",\"pairs\":" << pairs_.size()
      << "}";
  return out.str();
}

}  // namespace labelpose::drivers
