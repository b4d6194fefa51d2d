// SPDX-License-Identifier: Apache-2.0
// MbapFramer: cuts one TCP connection's byte stream into Modbus TCP frames (ADUs).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace labelpose::protocol {

/// Modbus TCP application header: transaction id, protocol id (0), length, unit id.
inline constexpr std::size_t kMbapHeaderBytes = 7;
/// Largest ADU (header + PDU of at most 253 bytes).
inline constexpr std::size_t kMaxAduBytes = 260;

/// libmodbus's modbus_receive() reads a frame with blocking waits on one socket, so a client
/// that sends half a header would stall every other client for the byte timeout. We therefore
/// frame each connection ourselves, from whatever bytes have arrived, and only hand complete
/// frames to libmodbus. Not thread-safe; one per connection.
class MbapFramer {
 public:
  enum class Next {
    kFrame,      ///< frame() holds one complete ADU
    kNeedMore,   ///< no complete frame yet (a partial one stays buffered)
    kMalformed,  ///< protocol id not 0 or length outside 2..254: close the connection
  };

  /// Appends received bytes.
  void feed(std::span<const std::uint8_t> bytes);
  /// Extracts the next frame, if any; call until it stops returning kFrame.
  Next next();
  /// The frame extracted by the last next() == kFrame.
  [[nodiscard]] std::span<const std::uint8_t> frame() const { return frame_; }
  [[nodiscard]] std::size_t buffered() const { return buffer_.size(); }

 private:
  std::vector<std::uint8_t> buffer_;
  std::vector<std::uint8_t> frame_;
};

}  // namespace labelpose::protocol
