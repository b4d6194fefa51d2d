// SPDX-License-Identifier: Apache-2.0
// PlcServer: the Modbus TCP server the robot PLC talks to, and the daemon's interface to it.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "pipeline/label_pose.hpp"
#include "pipeline/result.hpp"
#include "protocol/modbus_options.hpp"
#include "protocol/register_map.hpp"

namespace labelpose::protocol {

/// A request the protocol answered by itself: every command but a LOCATE the handler accepted
/// (whose outcome the daemon publishes). Read back from the register image once done_id is set,
/// so it is exactly what the PLC sees.
struct AnsweredRequest {
  std::uint16_t request_id = 0;
  std::uint16_t command = 0;  ///< register 0 as written (not necessarily a Command)
  std::uint16_t argument = 0;
  PlcStatus status = PlcStatus::kOk;
  std::uint16_t label_count = 0;
  std::uint16_t result_index = 0;
  std::uint32_t frame_seq = 0;     ///< SELECT: the pair its label came from; else 0
  std::uint32_t cycle_ms = 0;      ///< SELECT: that LOCATE's cycle time; else 0
  std::optional<LabelPose> label;  ///< SELECT answered OK: the label now in the result block
};

/// What the server asks of the daemon. Called on the Modbus thread, between two requests: each
/// call must return quickly (hand the work to another thread) because every client waits.
class PlcHandler {
 public:
  virtual ~PlcHandler() = default;
  /// A LOCATE with this id was accepted: capture a pair and run the pipeline, then call
  /// PlcServer::publish_captured and PlcServer::publish_outcome with the same id.
  /// Return false when the daemon cannot take it now; the PLC then gets BUSY.
  virtual bool on_locate(std::uint16_t request_id) = 0;
  /// RECIPE: switch to this recipe. Return false when there is no such recipe (BAD_INDEX).
  virtual bool on_recipe(std::uint16_t recipe_number) = 0;
  /// RESET: the PLC asks to clear an error state.
  virtual void on_reset() = 0;
  /// Once per new request_id that the protocol answered itself (BUSY, CAMERA_ERROR, SELECT,
  /// RESET, RECIPE, BAD_COMMAND, ...), after its done_id is in place: for the request log and
  /// the journal. The default records nothing.
  virtual void on_answered(const AnsweredRequest& /*answered*/) {}
};

/// What the daemon publishes when a LOCATE finishes.
struct LocateOutcome {
  std::uint16_t request_id = 0;                  ///< the id on_locate was called with
  PlcStatus status = PlcStatus::kPipelineError;  ///< kOk, kNoLabel, kCameraError, kPipelineError
  std::vector<LabelPose> labels;  ///< ordered by the best-label strategy, best first; output frame
  std::uint32_t frame_seq = 0;    ///< sequence number of the stereo pair
  std::uint32_t cycle_ms = 0;     ///< trigger (request accepted) to result
};

/// A snapshot of the server's counters, for the status page and tests.
struct PlcServerCounters {
  std::uint64_t clients = 0;           ///< connections open now
  std::uint64_t accepted = 0;          ///< connections accepted since start
  std::uint64_t rejected = 0;          ///< closed at accept: allowlist or max_clients
  std::uint64_t requests = 0;          ///< well-formed requests answered
  std::uint64_t malformed_frames = 0;  ///< connections closed for a bad frame
  std::uint64_t refused_writes = 0;    ///< writes answered with an exception
  std::uint64_t idle_timeouts = 0;     ///< connections closed for silence
  std::uint64_t commands = 0;          ///< commands run (request_id changes)
};

class PlcServerImpl;

/// The Modbus TCP server. One thread (started by start()) owns the sockets and the register
/// image; the publish_* calls post messages to it, so a PLC never reads a half-written result.
/// Non-copyable; the handler must outlive the server.
class PlcServer {
 public:
  PlcServer(ModbusOptions options, PlcHandler& handler);
  ~PlcServer();  ///< calls stop()
  PlcServer(const PlcServer&) = delete;
  PlcServer& operator=(const PlcServer&) = delete;

  /// Validates the options, binds the listening socket and starts the Modbus thread.
  /// Errors: invalid options, address in use, ... (the message names address and port).
  Status start();
  /// Stops the Modbus thread and closes every connection; returns within ~100 ms. Idempotent.
  void stop();
  /// Applies new options to the running server without losing the register image: a new
  /// listen/port binds the new socket (and closes the old one and every connection made to it),
  /// a new allowlist re-checks the open connections, a new word order or rotation convention
  /// re-encodes the published block; max_clients, idle_timeout_s and unit_id apply to what comes
  /// next. On error (invalid options, address in use) nothing changes. Waits (at most ~5 s) until
  /// the Modbus thread applied it. Call from the thread that called start().
  Status reconfigure(const ModbusOptions& options);
  /// The TCP port actually bound (useful with port 0); 0 before start().
  [[nodiscard]] int bound_port() const;

  // Thread-safe, from any thread; they return at once and take effect between two requests.
  /// Register 147: the images of this LOCATE are captured (the robot may move through the view).
  void publish_captured(std::uint16_t request_id);
  /// Writes status, counts and the block of labels[0], then done_id last, as one step. An
  /// outcome whose id is not the LOCATE currently running (e.g. after a stop) is dropped.
  void publish_outcome(const LocateOutcome& outcome);
  /// While true, a new LOCATE is answered CAMERA_ERROR at once (the handler is not called) and
  /// flag bit 1 of register 149 is set; false when the camera is back.
  void set_camera_error(bool camera_error);
  /// Register 148: the active recipe number (e.g. after a reload).
  void set_recipe(std::uint16_t recipe_number);

  [[nodiscard]] PlcServerCounters counters() const;

 private:
  std::unique_ptr<PlcServerImpl> impl_;
};

}  // namespace labelpose::protocol
