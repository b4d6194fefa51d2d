// SPDX-License-Identifier: Apache-2.0
// PlcProtocol: the register image and the request/ack/done handshake, without any socket.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "pipeline/label_pose.hpp"
#include "pipeline/rotation_conventions.hpp"
#include "protocol/ip_allowlist.hpp"
#include "protocol/modbus_options.hpp"
#include "protocol/plc_server.hpp"
#include "protocol/register_map.hpp"

namespace labelpose::protocol {

/// Modbus exception codes we answer with.
inline constexpr std::uint8_t kIllegalFunction = 0x01;      ///< unsupported FC, read-only client
inline constexpr std::uint8_t kIllegalDataAddress = 0x02;   ///< outside the map, or not writable
inline constexpr std::uint8_t kIllegalDataValue = 0x03;     ///< quantity out of range
inline constexpr std::uint8_t kGatewayTargetFailed = 0x0B;  ///< wrong unit id

/// What the transport must do with one request frame.
struct RequestVerdict {
  enum class Action {
    kReply,      ///< answer normally from the register image (libmodbus modbus_reply)
    kException,  ///< answer with exception `exception_code`
    kClose,      ///< the frame is inconsistent: close this connection without answering
  };
  Action action = Action::kClose;
  std::uint8_t exception_code = 0;
};

/// Encodes one label into registers 110..146 and 150..157 of `registers` (the whole map);
/// nullptr clears them. Rotation R = [x_axis y_axis z_axis] (label frame to output frame).
void write_label_block(std::span<std::uint16_t, reg::kMapSize> registers, const LabelPose* label,
                       WordOrder order, RotationConvention convention);

/// The handshake state machine. Everything that decides what a PLC sees lives here, as plain
/// functions of (state, request bytes), so tests and a fuzzer can drive it without sockets.
/// Not thread-safe: PlcServer's Modbus thread owns it.
class PlcProtocol {
 public:
  PlcProtocol(const ModbusOptions& options, PlcHandler& handler);

  /// Decides on one complete Modbus TCP frame (MBAP header + PDU, as MbapFramer cut it). A
  /// write to 0..2 is applied to the register image here, and a new request_id runs its command
  /// (calling the handler) before this returns, so the PLC's next read already sees the ack.
  RequestVerdict handle_request(std::span<const std::uint8_t> adu, ClientAccess access);

  /// +1 on register 100 (called once per second).
  void heartbeat_tick();
  /// A finished LOCATE from the daemon; dropped (returns false) unless it is the one running.
  bool apply_outcome(const LocateOutcome& outcome);
  /// Register 147, if `request_id` is the LOCATE running.
  void apply_captured(std::uint16_t request_id);
  void set_camera_error(bool camera_error);
  void set_recipe(std::uint16_t recipe_number);
  /// New options (a reload): the published values are re-encoded when word_order or rotation
  /// changed, so the block keeps meaning what it meant; the rest applies to the next request.
  void reconfigure(const ModbusOptions& options);

  /// The register image, addresses 0..157; libmodbus reads replies straight from it.
  [[nodiscard]] std::span<std::uint16_t, reg::kMapSize> registers() { return registers_; }
  [[nodiscard]] std::span<const std::uint16_t, reg::kMapSize> registers() const {
    return registers_;
  }
  /// The LOCATE waiting for its outcome, 0 when none.
  [[nodiscard]] std::uint16_t running_request() const { return running_id_; }
  [[nodiscard]] std::uint64_t commands() const { return commands_; }
  [[nodiscard]] std::uint64_t refused_writes() const { return refused_writes_; }

 private:
  RequestVerdict refuse_write(std::uint8_t code);
  void after_write(std::uint16_t first, std::uint16_t count);
  /// True when the handler accepted a LOCATE (its outcome is the daemon's to report).
  bool run_command(std::uint16_t request_id);
  /// Tells the handler what the PLC now sees for a request answered here.
  void report_answered(std::uint16_t request_id) const;
  /// Ends a request that carries no label: block cleared, then done_id last.
  void finish_without_result(std::uint16_t request_id, PlcStatus status);
  void publish_label(std::uint16_t request_id, PlcStatus status, std::size_t index);
  void set_u32(std::uint16_t address, std::uint32_t value);
  void update_flags();

  ModbusOptions options_;
  PlcHandler& handler_;
  std::array<std::uint16_t, reg::kMapSize> registers_{};
  std::uint16_t last_request_id_ = 0;  ///< the last id that ran a command
  std::uint16_t running_id_ = 0;       ///< LOCATE accepted by the handler, outcome pending
  bool camera_error_ = false;
  /// The last LOCATE's labels, for SELECT; cleared by LOCATE, RESET and RECIPE.
  std::vector<LabelPose> labels_;
  std::uint32_t labels_frame_seq_ = 0;
  std::uint32_t labels_cycle_ms_ = 0;
  std::uint64_t commands_ = 0;
  std::uint64_t refused_writes_ = 0;
};

}  // namespace labelpose::protocol
