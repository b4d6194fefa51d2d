// SPDX-License-Identifier: Apache-2.0
// PlcClient: the PLC side of the handshake over libmodbus, for `labelpose trigger`, tests, bench.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "pipeline/result.hpp"
#include "protocol/register_map.hpp"

typedef struct _modbus modbus_t;  // NOLINT: libmodbus's own spelling of its opaque type

namespace labelpose::protocol {

/// Registers 100..157 as read in one FC3 request, decoded.
struct PlcReply {
  std::uint16_t heartbeat = 0;
  std::uint16_t ack_id = 0;
  std::uint16_t done_id = 0;
  std::uint16_t status = 0;
  std::uint16_t label_count = 0;
  std::uint16_t result_index = 0;
  std::uint32_t frame_seq = 0;
  std::uint32_t cycle_ms = 0;
  std::array<float, 3> centroid_mm{};
  std::array<float, 3> x_axis{}, y_axis{}, z_axis{};
  std::array<float, 3> euler{};  ///< registers 134..139 in the server's configured convention
  float score = 0;
  std::uint16_t matches = 0;
  float long_side_mm = 0;
  float short_side_mm = 0;
  std::uint16_t captured_id = 0;
  std::uint16_t recipe = 0;
  std::uint16_t server_flags = 0;
  std::array<float, 4> quaternion_wxyz{};
};

/// Decodes registers 100..157 (58 words).
PlcReply decode_reply(const std::uint16_t* registers_100, WordOrder order);

/// One Modbus TCP connection to a labelpose server. Not thread-safe; one per thread.
class PlcClient {
 public:
  PlcClient() = default;
  ~PlcClient();
  PlcClient(const PlcClient&) = delete;
  PlcClient& operator=(const PlcClient&) = delete;

  /// Errors name host and port and say why (refused, timed out).
  Status connect(const std::string& host, int port, int unit_id, int timeout_ms);
  /// Reads 100..157 in one request, so the block and done_id come from the same instant.
  Result<PlcReply> read(WordOrder order);
  /// An id that differs from the last command's (ack_id + 1, skipping 0).
  Result<std::uint16_t> next_request_id();
  /// Writes command, argument and request_id in one FC16 request, then polls done_id every
  /// poll_ms until it equals request_id; error after timeout_ms.
  Result<PlcReply> run(Command command, std::uint16_t argument, std::uint16_t request_id,
                       WordOrder order, int poll_ms, int timeout_ms);
  /// The same with a raw command number (to exercise BAD_COMMAND).
  Result<PlcReply> run_raw(std::uint16_t command, std::uint16_t argument, std::uint16_t request_id,
                           WordOrder order, int poll_ms, int timeout_ms);

 private:
  modbus_t* ctx_ = nullptr;
  std::string where_;
};

}  // namespace labelpose::protocol
