// SPDX-License-Identifier: Apache-2.0
// StereoSource: the one interface through which the daemon and tools get synchronized pairs.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <variant>

namespace labelpose::drivers {

/// One camera's image of a pair.
struct CameraFrame {
  cv::Mat image;                  ///< CV_8UC1 (Mono/Bayer->gray) or CV_8UC3 (BGR)
  std::uint64_t frame_id = 0;     ///< the camera's own frame/block id
  std::int64_t timestamp_ns = 0;  ///< camera (or synthetic) timestamp
};

/// A synchronized left/right pair.
struct StereoFrame {
  CameraFrame left;
  CameraFrame right;
  std::uint64_t sequence = 0;  ///< source-wide pair counter, starts at 1
  std::string source_name;     ///< e.g. the file names or camera serials, for diagnostics
};

/// Why a grab failed.
enum class GrabErrorCode { kNotStreaming, kTimeout, kCameraLost, kIncomplete, kEndOfData, kIo };

struct GrabError {
  GrabErrorCode code = GrabErrorCode::kIo;
  std::string message;  ///< one clear line naming the camera/file at fault
};

/// A StereoFrame or a GrabError.
using GrabResult = std::variant<StereoFrame, GrabError>;

/// States:  closed --open()--> open --start()--> streaming --stop()--> open --close()--> closed
///          streaming --(camera lost)--> lost --(reconnected, settings re-applied)--> streaming
/// A grab is only valid in `streaming`; in `lost` it fails fast with kCameraLost.
enum class SourceState { kClosed, kOpen, kStreaming, kLost };

const char* to_string(SourceState s);
const char* to_string(GrabErrorCode c);

/// Counters a source keeps for the status page and metrics.
struct SourceCounters {
  std::uint64_t pairs = 0;
  std::uint64_t incomplete_frames = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t reconnects = 0;
  std::uint64_t unpaired_frames = 0;
};

/// Thread context: one thread owns a source (the daemon's camera thread); state() and counters()
/// may be called from any thread.
class StereoSource {
 public:
  virtual ~StereoSource() = default;
  /// Connects to the cameras / checks the files. Returns an error message on failure ("" = ok).
  virtual std::string open() = 0;
  virtual std::string start() = 0;
  /// Returns the next synchronized pair, waiting at most `timeout`.
  virtual GrabResult grab(std::chrono::milliseconds timeout) = 0;
  virtual void stop() = 0;
  virtual void close() = 0;
  [[nodiscard]] virtual SourceState state() const = 0;
  [[nodiscard]] virtual SourceCounters counters() const = 0;
  /// Camera settings as read back from the devices (JSON object text), for grab metadata.
  [[nodiscard]] virtual std::string settings_json() const = 0;
  /// Why the source was last lost, in the driver's words ("" if it never was). Kept after a
  /// source that reconnects by itself is back: its owner may look only after that (a loss and
  /// a reconnect both within one of its polls), and the loss must still be reported.
  [[nodiscard]] virtual std::string last_loss() const { return ""; }
};

}  // namespace labelpose::drivers
