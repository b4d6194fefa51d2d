// SPDX-License-Identifier: Apache-2.0
// Daemon: labelposed's threads (camera, pipeline worker, Modbus server) and their start/stop.
#pragma once

#include <spdlog/sinks/ringbuffer_sink.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "config/daemon_config.hpp"
#include "drivers/stereo_source.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/rigid_transform.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "protocol/plc_server.hpp"
#include "server/bounded_queue.hpp"
#include "server/metrics.hpp"
#include "server/published.hpp"
#include "server/request_recorder.hpp"

namespace labelpose::server {

/// Everything the threads read from the configuration, loaded and checked as one immutable
/// snapshot: a reload swaps the whole snapshot or nothing.
struct DaemonSettings {
  config::DaemonConfig config;
  StereoCalibration calibration;
  std::optional<RigidTransform> robot_from_cam;  ///< set when output.frame is robot
  /// The `cameras:` and `modbus:` sections as parsed YAML text: a reload re-opens the cameras /
  /// reconfigures the Modbus server only when its section changed.
  std::string cameras_fingerprint;
  std::string modbus_fingerprint;
};

/// Loads what the config refers to (calibration, robot_from_cam) and builds a pipeline for every
/// recipe once, so a reload with a bad calibration or recipe is refused before anything changes.
Result<std::shared_ptr<const DaemonSettings>> build_settings(const config::DaemonConfig& config);

/// A LOCATE on its way from the Modbus thread to the camera thread.
struct CaptureRequest {
  std::uint16_t request_id = 0;
  std::chrono::steady_clock::time_point trigger;
};

/// A captured pair (or the reason there is none) on its way to the pipeline worker.
struct PipelineJob {
  CaptureRequest request;
  std::optional<drivers::StereoFrame> frame;
  std::string camera_error;  ///< set when frame is empty
};

/// The last finished request, for anyone who wants it without Modbus (tests, status page).
/// Published once and never written again: readers on other threads share it as it is.
struct RequestRecord {
  protocol::LocateOutcome outcome;
  int recipe = 0;
  std::string message;    ///< pipeline or camera message
  PipelineResult result;  ///< camera frame with pixel corners (what the annotation draws)
  cv::Mat left, right;    ///< the captured pair (shared, not copied); empty when none
  std::shared_ptr<const DaemonSettings> settings;  ///< calibration and frame it was made with
  std::chrono::system_clock::time_point finished;
};

/// What the camera thread last saw, for the status page and /metrics.
struct CameraStatus {
  drivers::SourceState state = drivers::SourceState::kClosed;
  bool ok = false;  ///< pairs can be grabbed; false while CAMERA_ERROR is served
  drivers::SourceCounters counters;
};

class StatusHttpServer;

/// The daemon. Thread context: start/reload/stop from the main thread; the PlcHandler methods
/// are called on the Modbus thread and only post work.
///   main ──start()──> camera thread ──PipelineJob (queue of 1)──> worker thread
///   Modbus thread ──on_locate──> CaptureRequest (queue of 1) ──> camera thread
///   worker ──publish_outcome──> Modbus thread (register image), Published<RequestRecord>
class Daemon final : public protocol::PlcHandler {
 public:
  Daemon();
  ~Daemon() override;
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Start order: calibration → cameras → Modbus listener → threads → sd_notify READY=1.
  /// A camera that cannot be opened is not fatal (CAMERA_ERROR until it comes).
  Status start(const config::DaemonConfig& config, const std::string& config_path);
  /// SIGHUP: the new file replaces the running settings only if all of it loads and a changed
  /// `modbus:` section could be applied (bound); otherwise nothing changes. A changed `cameras:`
  /// section makes the camera thread close its source and open the new one (CAMERA_ERROR until
  /// it streams); a changed `output.journal` switches the journal file; a changed `http:`
  /// section restarts the status page (the old one stays if the new address cannot be bound).
  Status reload(const std::string& config_path);
  /// Stops the Modbus server, then the camera thread, then the worker; joins all.
  void stop();

  [[nodiscard]] int modbus_port() const;
  [[nodiscard]] Published<RequestRecord>::Snapshot latest() const { return latest_.latest(); }

  // For the status page (server/status_http.hpp); any thread, each a snapshot.
  [[nodiscard]] Published<CameraStatus>::Snapshot camera_status() const {
    return camera_status_.latest();
  }
  [[nodiscard]] std::shared_ptr<const DaemonSettings> current_settings() const {
    return settings();
  }
  [[nodiscard]] protocol::PlcServerCounters modbus_counters() const;
  [[nodiscard]] DaemonMetrics& metrics() { return metrics_; }
  [[nodiscard]] std::chrono::steady_clock::time_point started_at() const { return started_at_; }
  [[nodiscard]] const std::string& config_path() const { return config_path_; }
  /// The last warnings and errors logged, oldest first.
  [[nodiscard]] std::vector<std::string> recent_log() const;

  // PlcHandler (Modbus thread).
  bool on_locate(std::uint16_t request_id) override;
  bool on_recipe(std::uint16_t recipe_number) override;
  void on_reset() override;
  void on_answered(const protocol::AnsweredRequest& answered) override;

 private:
  void camera_loop(std::unique_ptr<drivers::StereoSource> source);
  /// `pipelines`: per recipe, those already built (and warmed up) before the thread started.
  void worker_loop(std::map<int, Pipeline> pipelines, std::pair<cv::Mat, cv::Mat> warm_pair);
  [[nodiscard]] std::shared_ptr<const DaemonSettings> settings() const;

  mutable std::mutex settings_mutex_;
  std::shared_ptr<const DaemonSettings> settings_;
  std::atomic<std::uint64_t> settings_generation_{0};

  std::unique_ptr<protocol::PlcServer> plc_;
  BoundedQueue<CaptureRequest> capture_queue_{1};
  BoundedQueue<PipelineJob> job_queue_{1};
  std::atomic<bool> in_flight_{false};
  std::atomic<bool> stopping_{false};
  std::atomic<bool> probe_camera_now_{false};
  std::atomic<int> active_recipe_{0};
  std::atomic<std::int64_t> camera_alive_ns_{0};
  mutable std::mutex camera_error_mutex_;
  std::string camera_error_text_;  ///< why the camera is not available ("" when it is)
  std::uint64_t watchdog_usec_ = 0;
  bool started_ = false;

  RequestRecorder recorder_;  ///< one log + journal line per request, its own thread
  Published<RequestRecord> latest_;
  Published<CameraStatus> camera_status_;
  DaemonMetrics metrics_;
  std::chrono::steady_clock::time_point started_at_ = std::chrono::steady_clock::now();
  std::string config_path_;
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> recent_log_;
  std::thread camera_thread_;
  std::thread worker_thread_;
  std::unique_ptr<StatusHttpServer> http_;  ///< last: it reads everything above
};

}  // namespace labelpose::server
