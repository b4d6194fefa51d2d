// SPDX-License-Identifier: Apache-2.0
// PlcProtocol: request validation, the command handshake and the result block encoding.
#include "protocol/plc_protocol.hpp"

#include <algorithm>
#include <cmath>

#include "protocol/mbap_framer.hpp"

namespace labelpose::protocol {
namespace {

constexpr std::uint8_t kFcReadHoldingRegisters = 0x03;
constexpr std::uint8_t kFcWriteSingleRegister = 0x06;
constexpr std::uint8_t kFcWriteMultipleRegisters = 0x10;
constexpr std::uint16_t kMaxReadRegisters = 125;   // Modbus spec limit for FC3
constexpr std::uint16_t kMaxWriteRegisters = 123;  // Modbus spec limit for FC16

std::uint16_t be16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((std::uint16_t{p[0]} << 8) | p[1]);
}

void put_f32(std::span<std::uint16_t, reg::kMapSize> r, std::uint16_t address, double value,
             WordOrder order) {
  const auto words = encode_f32(static_cast<float>(value), order);
  r[address] = words[0];
  r[address + 1] = words[1];
}

void put_vec3(std::span<std::uint16_t, reg::kMapSize> r, std::uint16_t address, const cv::Vec3d& v,
              WordOrder order) {
  for (int i = 0; i < 3; ++i) put_f32(r, static_cast<std::uint16_t>(address + 2 * i), v[i], order);
}

RequestVerdict reply() { return {RequestVerdict::Action::kReply, 0}; }
RequestVerdict exception(std::uint8_t code) { return {RequestVerdict::Action::kException, code}; }
RequestVerdict close_connection() { return {RequestVerdict::Action::kClose, 0}; }

}  // namespace

void write_label_block(std::span<std::uint16_t, reg::kMapSize> r, const LabelPose* label,
                       WordOrder order, RotationConvention convention) {
  std::fill(r.begin() + reg::kResultBlock, r.begin() + reg::kCapturedId, std::uint16_t{0});
  std::fill(r.begin() + reg::kQuaternion, r.begin() + reg::kResultBlockEnd, std::uint16_t{0});
  if (label == nullptr) return;
  put_vec3(r, reg::kCentroid, label->centroid_mm, order);
  put_vec3(r, reg::kXAxis, label->x_axis, order);
  put_vec3(r, reg::kYAxis, label->y_axis, order);
  put_vec3(r, reg::kZAxis, label->z_axis, order);
  const cv::Matx33d R(label->x_axis[0], label->y_axis[0], label->z_axis[0],  //
                      label->x_axis[1], label->y_axis[1], label->z_axis[1],  //
                      label->x_axis[2], label->y_axis[2], label->z_axis[2]);
  // Three registers pairs cannot hold a quaternion: 134..139 then keep the default KUKA set.
  const RotationConvention euler_convention =
      convention == RotationConvention::kQuaternion ? RotationConvention::kKukaABC : convention;
  const auto angles = rotation_to_convention(R, euler_convention);
  for (std::size_t i = 0; i < 3 && i < angles.size(); ++i)
    put_f32(r, static_cast<std::uint16_t>(reg::kEuler + 2 * i), angles[i], order);
  const auto quaternion = rotation_to_convention(R, RotationConvention::kQuaternion);
  for (std::size_t i = 0; i < 4 && i < quaternion.size(); ++i)
    put_f32(r, static_cast<std::uint16_t>(reg::kQuaternion + 2 * i), quaternion[i], order);
  put_f32(r, reg::kScore, label->score, order);
  r[reg::kMatches] = static_cast<std::uint16_t>(std::clamp(label->matches, 0, 65535));
  put_f32(r, reg::kLongSide, label->long_side_mm, order);
  put_f32(r, reg::kShortSide, label->short_side_mm, order);
}

PlcProtocol::PlcProtocol(const ModbusOptions& options, PlcHandler& handler)
    : options_(options), handler_(handler) {}

RequestVerdict PlcProtocol::refuse_write(std::uint8_t code) {
  ++refused_writes_;
  return exception(code);
}

RequestVerdict PlcProtocol::handle_request(std::span<const std::uint8_t> adu, ClientAccess access) {
  // MbapFramer guarantees the header and its length; re-checked so this stands alone.
  if (adu.size() < kMbapHeaderBytes + 1 || adu.size() > kMaxAduBytes) return close_connection();
  if (be16(&adu[2]) != 0 || be16(&adu[4]) != adu.size() - 6) return close_connection();
  const std::uint8_t unit = adu[6];
  const std::span<const std::uint8_t> pdu = adu.subspan(kMbapHeaderBytes);
  const std::uint8_t function = pdu[0];

  // Each function's PDU has a fixed shape; a frame that disagrees with it is garbage, and
  // libmodbus would read past it, so it never reaches modbus_reply.
  // Function codes with bit 7 set mark exception replies; no client sends them as requests.
  if (function & 0x80) return close_connection();
  switch (function) {
    case kFcReadHoldingRegisters:
    case kFcWriteSingleRegister:
      if (pdu.size() != 5) return close_connection();
      break;
    case kFcWriteMultipleRegisters:
      if (pdu.size() < 6 || pdu.size() != 6u + pdu[5]) return close_connection();
      break;
    default:
      break;
  }
  if (options_.unit_id != 0 && unit != options_.unit_id) return exception(kGatewayTargetFailed);

  switch (function) {
    case kFcReadHoldingRegisters: {
      const std::uint16_t address = be16(&pdu[1]);
      const std::uint16_t count = be16(&pdu[3]);
      if (count < 1 || count > kMaxReadRegisters) return exception(kIllegalDataValue);
      if (std::uint32_t{address} + count > reg::kMapSize) return exception(kIllegalDataAddress);
      return reply();
    }
    case kFcWriteSingleRegister: {
      if (access != ClientAccess::kReadWrite) return refuse_write(kIllegalFunction);
      const std::uint16_t address = be16(&pdu[1]);
      if (address >= reg::kPlcWritableEnd) return refuse_write(kIllegalDataAddress);
      registers_[address] = be16(&pdu[3]);
      after_write(address, 1);
      return reply();
    }
    case kFcWriteMultipleRegisters: {
      if (access != ClientAccess::kReadWrite) return refuse_write(kIllegalFunction);
      const std::uint16_t address = be16(&pdu[1]);
      const std::uint16_t count = be16(&pdu[3]);
      if (count < 1 || count > kMaxWriteRegisters || pdu[5] != 2 * count)
        return refuse_write(kIllegalDataValue);
      if (std::uint32_t{address} + count > reg::kPlcWritableEnd)
        return refuse_write(kIllegalDataAddress);
      for (std::uint16_t i = 0; i < count; ++i) registers_[address + i] = be16(&pdu[6 + 2 * i]);
      after_write(address, count);
      return reply();
    }
    default:
      return exception(kIllegalFunction);
  }
}

void PlcProtocol::after_write(std::uint16_t first, std::uint16_t count) {
  // Only a write that covers request_id can start a command; command and argument written in
  // the same request are already in place because the whole write was applied first.
  if (first > reg::kRequestId || first + count <= reg::kRequestId) return;
  const std::uint16_t id = registers_[reg::kRequestId];
  if (id == 0 || id == last_request_id_) return;
  last_request_id_ = id;
  if (!run_command(id)) report_answered(id);
}

void PlcProtocol::report_answered(std::uint16_t id) const {
  AnsweredRequest a;
  a.request_id = id;
  a.command = registers_[reg::kCommand];
  a.argument = registers_[reg::kArgument];
  a.status = static_cast<PlcStatus>(registers_[reg::kStatus]);
  a.label_count = registers_[reg::kLabelCount];
  a.result_index = registers_[reg::kResultIndex];
  a.frame_seq = decode_u32(&registers_[reg::kFrameSeq], options_.word_order);
  a.cycle_ms = decode_u32(&registers_[reg::kCycleMs], options_.word_order);
  if (a.command == static_cast<std::uint16_t>(Command::kSelect) && a.status == PlcStatus::kOk &&
      a.result_index < labels_.size())
    a.label = labels_[a.result_index];
  handler_.on_answered(a);
}

bool PlcProtocol::run_command(std::uint16_t id) {
  ++commands_;
  const std::uint16_t command = registers_[reg::kCommand];
  const std::uint16_t argument = registers_[reg::kArgument];
  // Every branch but an accepted LOCATE ends the request here (false: answered by us).
  auto answer = [&](PlcStatus status) {
    finish_without_result(id, status);
    return false;
  };
  switch (command) {
    case static_cast<std::uint16_t>(Command::kLocate):
      if (running_id_ != 0) return answer(PlcStatus::kBusy);
      if (camera_error_) {
        labels_.clear();
        return answer(PlcStatus::kCameraError);
      }
      if (!handler_.on_locate(id)) return answer(PlcStatus::kBusy);
      // Accepted: ack now, done_id (and the block) stay those of the previous request until the
      // outcome arrives, so the old result never shows under the new id.
      labels_.clear();
      running_id_ = id;
      registers_[reg::kAckId] = id;
      update_flags();
      return true;
    case static_cast<std::uint16_t>(Command::kSelect):
      if (running_id_ != 0) return answer(PlcStatus::kBusy);
      if (argument >= labels_.size()) return answer(PlcStatus::kBadIndex);
      publish_label(id, PlcStatus::kOk, argument);
      return false;
    case static_cast<std::uint16_t>(Command::kReset):
      // RESET also abandons a LOCATE that never finished, so the PLC can always recover; its
      // late outcome is then dropped.
      handler_.on_reset();
      running_id_ = 0;
      labels_.clear();
      update_flags();
      return answer(camera_error_ ? PlcStatus::kCameraError : PlcStatus::kOk);
    case static_cast<std::uint16_t>(Command::kRecipe):
      if (running_id_ != 0) return answer(PlcStatus::kBusy);
      labels_.clear();
      if (!handler_.on_recipe(argument)) return answer(PlcStatus::kBadIndex);
      registers_[reg::kRecipe] = argument;
      return answer(PlcStatus::kOk);
    default:
      return answer(PlcStatus::kBadCommand);
  }
}

void PlcProtocol::set_u32(std::uint16_t address, std::uint32_t value) {
  const auto words = encode_u32(value, options_.word_order);
  registers_[address] = words[0];
  registers_[address + 1] = words[1];
}

void PlcProtocol::finish_without_result(std::uint16_t id, PlcStatus status) {
  registers_[reg::kAckId] = id;
  registers_[reg::kStatus] = static_cast<std::uint16_t>(status);
  // A SELECT with a bad index still tells how many labels there are to page through.
  registers_[reg::kLabelCount] =
      status == PlcStatus::kBadIndex ? static_cast<std::uint16_t>(labels_.size()) : 0;
  registers_[reg::kResultIndex] =
      status == PlcStatus::kBadIndex ? registers_[reg::kArgument] : std::uint16_t{0};
  set_u32(reg::kFrameSeq, 0);
  set_u32(reg::kCycleMs, 0);
  write_label_block(registers_, nullptr, options_.word_order, options_.rotation);
  registers_[reg::kDoneId] = id;
}

void PlcProtocol::publish_label(std::uint16_t id, PlcStatus status, std::size_t index) {
  registers_[reg::kAckId] = id;
  registers_[reg::kStatus] = static_cast<std::uint16_t>(status);
  registers_[reg::kLabelCount] =
      static_cast<std::uint16_t>(std::min<std::size_t>(labels_.size(), 65535));
  registers_[reg::kResultIndex] = static_cast<std::uint16_t>(index);
  set_u32(reg::kFrameSeq, labels_frame_seq_);
  set_u32(reg::kCycleMs, labels_cycle_ms_);
  write_label_block(registers_, &labels_[index], options_.word_order, options_.rotation);
  registers_[reg::kDoneId] = id;
}

void PlcProtocol::heartbeat_tick() { ++registers_[reg::kHeartbeat]; }

bool PlcProtocol::apply_outcome(const LocateOutcome& outcome) {
  if (running_id_ == 0 || outcome.request_id != running_id_) return false;
  running_id_ = 0;
  update_flags();
  PlcStatus status = outcome.status;
  if (status == PlcStatus::kOk && outcome.labels.empty()) status = PlcStatus::kNoLabel;
  if (status == PlcStatus::kOk) {
    labels_ = outcome.labels;
    labels_frame_seq_ = outcome.frame_seq;
    labels_cycle_ms_ = outcome.cycle_ms;
    publish_label(outcome.request_id, status, 0);
    return true;
  }
  labels_.clear();
  // The same order as finish_without_result, with this pair's numbers before done_id.
  registers_[reg::kStatus] = static_cast<std::uint16_t>(status);
  registers_[reg::kLabelCount] = 0;
  registers_[reg::kResultIndex] = 0;
  set_u32(reg::kFrameSeq, outcome.frame_seq);
  set_u32(reg::kCycleMs, outcome.cycle_ms);
  write_label_block(registers_, nullptr, options_.word_order, options_.rotation);
  registers_[reg::kDoneId] = outcome.request_id;
  return true;
}

void PlcProtocol::apply_captured(std::uint16_t request_id) {
  if (request_id != 0 && request_id == running_id_) registers_[reg::kCapturedId] = request_id;
}

void PlcProtocol::set_camera_error(bool camera_error) {
  camera_error_ = camera_error;
  update_flags();
}

void PlcProtocol::set_recipe(std::uint16_t recipe_number) {
  registers_[reg::kRecipe] = recipe_number;
}

void PlcProtocol::reconfigure(const ModbusOptions& options) {
  const ModbusOptions old = options_;
  options_ = options;
  auto f32_slots = [](auto&& each) {
    for (std::uint16_t a = reg::kResultBlock; a < reg::kMatches; a += 2) each(a);
    for (std::uint16_t a = reg::kLongSide; a < reg::kCapturedId; a += 2) each(a);
    for (std::uint16_t a = reg::kQuaternion; a < reg::kResultBlockEnd; a += 2) each(a);
  };
  if (old.word_order != options_.word_order) {
    // The two orders are each other's word swap; bytes inside a register never change.
    auto swap_words = [&](std::uint16_t a) { std::swap(registers_[a], registers_[a + 1]); };
    swap_words(reg::kFrameSeq);
    swap_words(reg::kCycleMs);
    f32_slots(swap_words);
  }
  if (old.rotation != options_.rotation) {
    bool empty = true;
    f32_slots(
        [&](std::uint16_t a) { empty = empty && registers_[a] == 0 && registers_[a + 1] == 0; });
    if (!empty) {
      // Recomputed from the axes in the block, so it holds whatever label is published.
      auto vec = [&](std::uint16_t a) {
        return cv::Vec3d(decode_f32(&registers_[a], options_.word_order),
                         decode_f32(&registers_[a + 2], options_.word_order),
                         decode_f32(&registers_[a + 4], options_.word_order));
      };
      LabelPose label;
      label.centroid_mm = vec(reg::kCentroid);
      label.x_axis = vec(reg::kXAxis);
      label.y_axis = vec(reg::kYAxis);
      label.z_axis = vec(reg::kZAxis);
      label.score = decode_f32(&registers_[reg::kScore], options_.word_order);
      label.matches = registers_[reg::kMatches];
      label.long_side_mm = decode_f32(&registers_[reg::kLongSide], options_.word_order);
      label.short_side_mm = decode_f32(&registers_[reg::kShortSide], options_.word_order);
      write_label_block(registers_, &label, options_.word_order, options_.rotation);
    }
  }
}

void PlcProtocol::update_flags() {
  std::uint16_t flags = 0;
  if (running_id_ != 0) flags |= kFlagLocateRunning;
  if (camera_error_) flags |= kFlagCameraError;
  registers_[reg::kServerFlags] = flags;
}

}  // namespace labelpose::protocol
