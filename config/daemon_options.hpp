// SPDX-License-Identifier: Apache-2.0
// The daemon's own option structs (output, journal, diagnostics, log, recipes' identity).
#pragma once

#include <string>

#include "pipeline/result.hpp"

namespace labelpose::config {

/// Which frame published poses are in.
enum class OutputFrame {
  kCamera,  ///< the left camera frame (x right, y down, z forward), as the pipeline computes it
  kRobot,   ///< the robot base frame: robot_from_cam applied before publishing
};

/// `output:` — what the robot gets and where results are recorded.
struct OutputOptions {
  OutputFrame frame = OutputFrame::kCamera;
  /// File written by `labelpose handeye` (OpenCV YAML, key robot_from_cam, mm); needed for robot.
  std::string robot_from_cam;
  /// JSON-lines results journal, one line per request, flushed per line; "" = no journal.
  std::string journal;

  [[nodiscard]] Status validate() const {
    if (frame == OutputFrame::kRobot && robot_from_cam.empty())
      return Status::Fail("output.frame is robot but output.robot_from_cam is not set");
    return Status::Ok();
  }
};

/// `diagnostics:` — annotated images of recent and failed requests, in a bounded directory.
struct DiagnosticsOptions {
  std::string dir;        ///< "" = no diagnostics images
  int keep = 20;          ///< images of successful requests kept (oldest deleted first)
  int keep_failed = 100;  ///< images of failed requests (no label, errors) kept separately

  [[nodiscard]] Status validate() const {
    if (keep < 0) return Status::Fail("diagnostics.keep must be >= 0");
    if (keep_failed < 0) return Status::Fail("diagnostics.keep_failed must be >= 0");
    return Status::Ok();
  }
};

enum class LogLevel { kTrace, kDebug, kInfo, kWarn, kError };

/// `log:` — spdlog to stderr (journald under systemd).
struct LogOptions {
  LogLevel level = LogLevel::kInfo;
};

/// `server:` — the daemon's own timing knobs.
struct ServerOptions {
  int grab_timeout_ms = 2000;        ///< one pair must arrive within this, else CAMERA_ERROR
  int reconnect_interval_ms = 1000;  ///< camera re-open attempts while it is lost

  [[nodiscard]] Status validate() const {
    if (grab_timeout_ms <= 0) return Status::Fail("server.grab_timeout_ms must be > 0");
    if (reconnect_interval_ms <= 0) return Status::Fail("server.reconnect_interval_ms must be > 0");
    return Status::Ok();
  }
};

/// `http:` — the status page and metrics (server/status_http.hpp). Read-only by design: nothing
/// served over HTTP changes configuration or calibration.
struct HttpOptions {
  bool enabled = true;
  std::string listen = "127.0.0.1";  ///< this machine only, unless the cell's network needs it
  int port = 8080;                   ///< 0 = ephemeral (the log line says which)
  bool allow_trigger = false;        ///< a LOCATE button on the page; the robot owns the cell
  int threads = 4;                   ///< HTTP worker threads (run at a lower priority)

  [[nodiscard]] Status validate() const {
    if (listen.empty()) return Status::Fail("http.listen must not be empty");
    if (port < 0 || port > 65535) return Status::Fail("http.port must be in 0..65535");
    if (threads < 1 || threads > 64) return Status::Fail("http.threads must be in 1..64");
    return Status::Ok();
  }
};

}  // namespace labelpose::config
