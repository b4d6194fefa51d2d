// SPDX-License-Identifier: Apache-2.0
// The PLC-facing Modbus holding-register map: addresses, command and status codes, 32-bit encoding.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace labelpose::protocol {

/// Holding-register addresses, 0-based (a PLC that counts from 1 adds 1). Addresses 0..2 are
/// written by the PLC; 100 and up are written by the server and read-only for every client.
/// The addresses up to 148 are fixed by the robot-cell interface; 149..157 are our extension.
namespace reg {
inline constexpr std::uint16_t kCommand = 0;         ///< PLC: a Command code
inline constexpr std::uint16_t kArgument = 1;        ///< PLC: SELECT index / RECIPE number
inline constexpr std::uint16_t kRequestId = 2;       ///< PLC: a new non-zero value runs the command
inline constexpr std::uint16_t kPlcWritableEnd = 3;  ///< one past the last PLC-writable address

inline constexpr std::uint16_t kHeartbeat = 100;    ///< +1 every second, wraps 65535 -> 0
inline constexpr std::uint16_t kAckId = 101;        ///< request accepted (or refused: see status)
inline constexpr std::uint16_t kDoneId = 102;       ///< its results are all in place; written last
inline constexpr std::uint16_t kStatus = 103;       ///< PlcStatus of request done_id
inline constexpr std::uint16_t kLabelCount = 104;   ///< labels found by the last LOCATE
inline constexpr std::uint16_t kResultIndex = 105;  ///< which of them the block below holds
inline constexpr std::uint16_t kFrameSeq = 106;     ///< uint32, 106..107
inline constexpr std::uint16_t kCycleMs = 108;      ///< uint32, 108..109, trigger to result

inline constexpr std::uint16_t kResultBlock = 110;  ///< first register of the result block
inline constexpr std::uint16_t kCentroid = 110;     ///< float32 x y z (mm), 110..115
inline constexpr std::uint16_t kXAxis = 116;        ///< float32 unit vector, 116..121
inline constexpr std::uint16_t kYAxis = 122;        ///< float32 unit vector, 122..127
inline constexpr std::uint16_t kZAxis = 128;        ///< float32 unit vector, 128..133
inline constexpr std::uint16_t kEuler = 134;        ///< float32 three angles (deg), 134..139
inline constexpr std::uint16_t kScore = 140;        ///< float32, 140..141
inline constexpr std::uint16_t kMatches = 142;      ///< uint16 (saturated)
inline constexpr std::uint16_t kLongSide = 143;     ///< float32 mm, 143..144
inline constexpr std::uint16_t kShortSide = 145;    ///< float32 mm, 145..146
inline constexpr std::uint16_t kCapturedId = 147;   ///< request whose images are captured
inline constexpr std::uint16_t kRecipe = 148;       ///< active recipe number

// Extension (not in the original interface; documented in docs/modbus.md).
inline constexpr std::uint16_t kServerFlags = 149;     ///< bit 0 LOCATE running, bit 1 camera error
inline constexpr std::uint16_t kQuaternion = 150;      ///< float32 w x y z, 150..157, always filled
inline constexpr std::uint16_t kResultBlockEnd = 158;  ///< one past the last result register

inline constexpr std::uint16_t kServerFirst = 100;  ///< first server-written address
inline constexpr std::uint16_t kMapSize = 158;      ///< registers 0..157 exist (3..99 read as 0)
}  // namespace reg

inline constexpr std::uint16_t kFlagLocateRunning = 1u << 0;
inline constexpr std::uint16_t kFlagCameraError = 1u << 1;

/// Values of register 0.
enum class Command : std::uint16_t { kLocate = 1, kSelect = 2, kReset = 3, kRecipe = 4 };

/// Values of register 103.
enum class PlcStatus : std::uint16_t {
  kOk = 0,
  kBusy = 1,
  kNoLabel = 2,
  kCameraError = 3,
  kPipelineError = 4,
  kBadCommand = 5,
  kBadIndex = 6,
};

/// "OK", "BUSY", "NO_LABEL", ... ; "UNKNOWN" for a value outside the enum.
[[nodiscard]] std::string_view status_name(std::uint16_t status);
[[nodiscard]] inline std::string_view status_name(PlcStatus status) {
  return status_name(static_cast<std::uint16_t>(status));
}

/// Order of the two registers of a float32 or uint32: kBig = high word at the lower address
/// (the default), kLittle = low word first. Bytes inside a register are always big-endian, as
/// Modbus defines them.
enum class WordOrder { kBig, kLittle };

[[nodiscard]] std::optional<WordOrder> parse_word_order(std::string_view text);  // "big"|"little"
[[nodiscard]] std::string_view to_string(WordOrder order);

[[nodiscard]] std::array<std::uint16_t, 2> encode_u32(std::uint32_t value, WordOrder order);
[[nodiscard]] std::uint32_t decode_u32(const std::uint16_t* words, WordOrder order);
[[nodiscard]] std::array<std::uint16_t, 2> encode_f32(float value, WordOrder order);
[[nodiscard]] float decode_f32(const std::uint16_t* words, WordOrder order);

}  // namespace labelpose::protocol
