// SPDX-License-Identifier: Apache-2.0
// FileSource: a StereoSource that replays recorded or rendered image pairs from disk.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "drivers/stereo_source.hpp"

namespace labelpose::drivers {

/// One side of the files driver. YAML: `cameras.left: {glob: "data/sample/*/left.png"}`.
struct FileCameraOptions {
  /// Shell glob (glob(3)); matches are sorted by name and paired with the other side by order.
  std::string glob;
};

/// YAML: `cameras: {driver: files, left: {glob: ...}, right: {glob: ...}, loop: true}` or
/// `cameras: {driver: files, directory: DIR}`.
struct FileSourceOptions {
  FileCameraOptions left;
  FileCameraOptions right;
  /// Alternative to the globs: a directory of recorded pairs as `labelpose grab` writes them
  /// (`NNNN_left.png`, `NNNN_right.png`). Used when non-empty; the globs must then be empty.
  std::string directory;
  /// After the last pair start again at the first (true) or fail with kEndOfData (false).
  bool loop = true;
  /// Load images as BGR (CV_8UC3) instead of gray (CV_8UC1).
  bool color = false;
  /// Spacing of the synthetic timestamps: pair k (1-based) has timestamp k * frame_period_ms.
  double frame_period_ms = 100.0;

  // Fault injection, for tests of the daemon's camera-loss handling. Both off by default.
  /// > 0: after this many delivered pairs the source goes `lost`; the next `fail_count` grabs fail
  /// with kCameraLost, then it "reconnects" (counters().reconnects + 1) and streams again.
  std::uint64_t fail_after = 0;
  /// Number of failing grabs per injected loss (0 = stay lost until close()).
  std::uint64_t fail_count = 3;
  /// Non-empty: while a file exists at this path the source is `lost` and grabs fail with
  /// kCameraLost; when it is removed the next grab "reconnects" and streams again.
  std::string lost_flag_file;

  /// "" when valid, else a message naming the offending key (e.g. "cameras.left.glob: ...").
  [[nodiscard]] std::string validate() const;
};

/// Thread context: all methods but state()/counters()/settings_json() from the owning thread.
class FileSource : public StereoSource {
 public:
  explicit FileSource(FileSourceOptions options);
  /// Lists the files and checks that both sides have the same non-zero count (images are read
  /// at grab time; an unreadable file, one in a format not read (drivers/image_header.hpp) or
  /// one larger than kMaxImagePixels (drivers/image_file.hpp) fails that grab with kIo naming the
  /// file).
  std::string open() override;
  std::string start() override;
  GrabResult grab(std::chrono::milliseconds timeout) override;
  void stop() override;
  void close() override;
  [[nodiscard]] SourceState state() const override;
  [[nodiscard]] SourceCounters counters() const override;
  [[nodiscard]] std::string settings_json() const override;

  /// The paired file names found by open(), in delivery order.
  [[nodiscard]] const std::vector<std::pair<std::string, std::string>>& pairs() const {
    return pairs_;
  }

 private:
  FileSourceOptions options_;
  std::vector<std::pair<std::string, std::string>> pairs_;
  std::size_t next_ = 0;
  std::uint64_t sequence_ = 0;
  std::uint64_t failures_left_ = 0;
  std::atomic<SourceState> state_{SourceState::kClosed};
  mutable std::mutex counters_mutex_;
  SourceCounters counters_;
};

}  // namespace labelpose::drivers
