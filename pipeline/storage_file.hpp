// SPDX-License-Identifier: Apache-2.0
// Reading the OpenCV FileStorage files we are given (stereo calibration, robot_from_cam).
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>

#include "pipeline/result.hpp"

namespace YAML {
class Node;
}

namespace labelpose {

/// The top level of an OpenCV FileStorage YAML or JSON file (what cv::FileStorage writes:
/// `%YAML:1.0`, then keys whose matrices are `!!opencv-matrix` maps, or `"type_id":
/// "opencv-matrix"` in JSON), parsed with yaml-cpp.
///
/// Why not cv::FileStorage's own reader: tests/fuzz/fuzz_calibration found five malformed
/// YAML files on which Debian's OpenCV 4.6 never returns (a start or a SIGHUP would hang the
/// daemon) and XML files on which it dereferences null pointers. Each fix refused one more
/// shape of line and the fuzzer found the next, so these files are now read by yaml-cpp (the
/// YAML parser the daemon already trusts with its configuration, fuzzed by fuzz_config), and
/// only the opencv-matrix layout (rows, cols, dt, data) is interpreted here. Files are still
/// written by cv::FileStorage; OpenCV's stereo_calib sample output reads the same way.
///
/// Errors name the file, the line (1-based) and the key: "calib.yaml:12: D1: rows must be an
/// integer 1..16".
/// Refuses a file name cv::FileStorage would write as something StorageFile does not read back:
/// ".xml" (XML) and ".gz" (compressed), any case. Every other name is written as YAML, or JSON
/// for ".json". Error: "PATH: ...".
Status check_storage_path(const std::string& path);

class StorageFile {
 public:
  /// Parses `text`; `name` (the file, for messages) starts every error.
  static Result<StorageFile> parse(std::string_view text, const std::string& name);
  /// Reads the file `path` (at most 1 MiB) and parses it.
  static Result<StorageFile> load(const std::string& path);

  [[nodiscard]] bool has(const std::string& key) const;
  /// The opencv-matrix at `key` as CV_64F, rows x cols as the file says, each 1..max_side
  /// (checked before anything is allocated: a file may claim 100000 x 100000).
  Status matrix(const std::string& key, int max_side, cv::Mat& out) const;
  /// An integer at `key`; `out` is left alone when the key is absent.
  Status optional_int(const std::string& key, int& out) const;
  /// A string at `key`; `out` is left alone when the key is absent.
  Status optional_string(const std::string& key, std::string& out) const;
  [[nodiscard]] const std::string& name() const { return name_; }

 private:
  StorageFile(std::string name, std::shared_ptr<const YAML::Node> root);
  std::string name_;
  std::shared_ptr<const YAML::Node> root_;  // a map (checked by parse)
};

}  // namespace labelpose
