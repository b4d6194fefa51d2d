// SPDX-License-Identifier: Apache-2.0
// RequestRecorder: the one log line and the one journal line of every PLC request, on its own
// thread.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "pipeline/label_pose.hpp"
#include "protocol/register_map.hpp"

namespace labelpose::server {

/// What is recorded of one request, whoever answered it: the pipeline worker (an accepted
/// LOCATE) or the Modbus thread (BUSY, CAMERA_ERROR at once, SELECT, RESET, RECIPE, ...).
struct RequestEntry {
  std::string time;  ///< UTC ISO 8601 with ms, stamped when the request was answered
  std::uint16_t request_id = 0;
  std::uint16_t command = 0;  ///< register 0 (1 LOCATE, 2 SELECT, 3 RESET, 4 RECIPE, other)
  std::uint16_t argument = 0;
  /// The status the PLC saw (status_name of a PlcStatus), or "ABORTED" for a LOCATE the daemon
  /// accepted but could not finish because it stopped.
  std::string status;
  std::string answered_by;  ///< "pipeline" | "modbus" | "daemon"
  int recipe = 0;
  std::uint32_t frame_seq = 0;
  std::uint32_t cycle_ms = 0;
  std::uint16_t label_count = 0;
  std::uint16_t result_index = 0;
  std::string frame;              ///< output frame of the poses: camera | robot
  std::string message;            ///< pipeline/camera message, "" if none
  std::string source;             ///< the pair's source name, "" if no pair
  std::vector<LabelPose> labels;  ///< LOCATE: every label published; SELECT: the selected one
  nlohmann::json pipeline;        ///< LOCATE with a pair: the pipeline's result JSON; else null
};

/// "LOCATE", "SELECT", "RESET", "RECIPE", or "COMMAND_<n>" for a code that is none of them.
std::string command_name(std::uint16_t command);
/// UTC now as 2026-12-14T10:11:12.345Z.
std::string utc_iso8601_now();

/// Owns the results journal (`output.journal`) and writes, for every recorded request, one spdlog
/// line (id, command, status, labels, cycle time) and one JSON line, in the order recorded.
/// record() only queues, so the Modbus thread and the worker never wait for a disk.
/// Thread context: record() from any thread; start/set_journal/stop from the daemon's main
/// thread; the journal file is touched only by the recorder's own thread.
class RequestRecorder {
 public:
  RequestRecorder() = default;
  ~RequestRecorder();  ///< stop()
  RequestRecorder(const RequestRecorder&) = delete;
  RequestRecorder& operator=(const RequestRecorder&) = delete;

  /// Starts the thread with this journal path ("" = no journal file; log lines still written).
  void start(const std::string& journal_path);
  /// Switches the journal file (a reload); takes effect before the next record written.
  void set_journal(const std::string& journal_path);
  /// Queues one entry. Never blocks; entries beyond kMaxPending are counted, logged and dropped.
  void record(RequestEntry entry);
  /// Writes everything queued, then ends the thread. Idempotent.
  void stop();

  /// Entries written to the journal / dropped because the queue was full, since start.
  [[nodiscard]] std::uint64_t written() const;
  [[nodiscard]] std::uint64_t dropped() const;

  static constexpr std::size_t kMaxPending = 10000;

 private:
  void run();

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<RequestEntry> pending_;
  std::optional<std::string> journal_change_;
  bool stopping_ = false;
  std::uint64_t written_ = 0;
  std::uint64_t dropped_ = 0;
  std::thread thread_;
};

}  // namespace labelpose::server
