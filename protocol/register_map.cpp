// SPDX-License-Identifier: Apache-2.0
// Status names and the two-register encoding of 32-bit values.
#include "protocol/register_map.hpp"

#include <bit>

namespace labelpose::protocol {

std::string_view status_name(std::uint16_t status) {
  switch (static_cast<PlcStatus>(status)) {
    case PlcStatus::kOk:
      return "OK";
    case PlcStatus::kBusy:
      return "BUSY";
    case PlcStatus::kNoLabel:
      return "NO_LABEL";
    case PlcStatus::kCameraError:
      return "CAMERA_ERROR";
    case PlcStatus::kPipelineError:
      return "PIPELINE_ERROR";
    case PlcStatus::kBadCommand:
      return "BAD_COMMAND";
    case PlcStatus::kBadIndex:
      return "BAD_INDEX";
  }
  return "UNKNOWN";
}

std::optional<WordOrder> parse_word_order(std::string_view text) {
  if (text == "big") return WordOrder::kBig;
  if (text == "little") return WordOrder::kLittle;
  return std::nullopt;
}

std::string_view to_string(WordOrder order) { return order == WordOrder::kBig ? "big" : "little"; }

std::array<std::uint16_t, 2> encode_u32(std::uint32_t value, WordOrder order) {
  const auto high = static_cast<std::uint16_t>(value >> 16);
  const auto low = static_cast<std::uint16_t>(value & 0xFFFFu);
  if (order == WordOrder::kBig) return {high, low};
  return {low, high};
}

std::uint32_t decode_u32(const std::uint16_t* words, WordOrder order) {
  const std::uint32_t first = words[0];
  const std::uint32_t second = words[1];
  return order == WordOrder::kBig ? (first << 16) | second : (second << 16) | first;
}

std::array<std::uint16_t, 2> encode_f32(float value, WordOrder order) {
  return encode_u32(std::bit_cast<std::uint32_t>(value), order);
}

float decode_f32(const std::uint16_t* words, WordOrder order) {
  return std::bit_cast<float>(decode_u32(words, order));
}

}  // namespace labelpose::protocol
