// SPDX-License-Identifier: Apache-2.0
// PlcClient over libmodbus's TCP client.
#include "protocol/plc_client.hpp"

#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>
#include <thread>

namespace labelpose::protocol {
namespace {

constexpr int kBlockCount = reg::kMapSize - reg::kServerFirst;  // 100..157

std::array<float, 3> vec3(const std::uint16_t* r, std::uint16_t address, WordOrder order) {
  const std::uint16_t* p = r + (address - reg::kServerFirst);
  return {decode_f32(p, order), decode_f32(p + 2, order), decode_f32(p + 4, order)};
}

}  // namespace

PlcReply decode_reply(const std::uint16_t* r, WordOrder order) {
  auto at = [&](std::uint16_t address) { return r + (address - reg::kServerFirst); };
  PlcReply p;
  p.heartbeat = *at(reg::kHeartbeat);
  p.ack_id = *at(reg::kAckId);
  p.done_id = *at(reg::kDoneId);
  p.status = *at(reg::kStatus);
  p.label_count = *at(reg::kLabelCount);
  p.result_index = *at(reg::kResultIndex);
  p.frame_seq = decode_u32(at(reg::kFrameSeq), order);
  p.cycle_ms = decode_u32(at(reg::kCycleMs), order);
  p.centroid_mm = vec3(r, reg::kCentroid, order);
  p.x_axis = vec3(r, reg::kXAxis, order);
  p.y_axis = vec3(r, reg::kYAxis, order);
  p.z_axis = vec3(r, reg::kZAxis, order);
  p.euler = vec3(r, reg::kEuler, order);
  p.score = decode_f32(at(reg::kScore), order);
  p.matches = *at(reg::kMatches);
  p.long_side_mm = decode_f32(at(reg::kLongSide), order);
  p.short_side_mm = decode_f32(at(reg::kShortSide), order);
  p.captured_id = *at(reg::kCapturedId);
  p.recipe = *at(reg::kRecipe);
  p.server_flags = *at(reg::kServerFlags);
  for (int i = 0; i < 4; ++i)
    p.quaternion_wxyz[static_cast<std::size_t>(i)] =
        decode_f32(at(reg::kQuaternion) + 2 * i, order);
  return p;
}

PlcClient::~PlcClient() {
  if (ctx_ != nullptr) {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
}

Status PlcClient::connect(const std::string& host, int port, int unit_id, int timeout_ms) {
  where_ = host + ":" + std::to_string(port);
  // The protocol-independent variant resolves names ("localhost", a PLC's DNS name) and IPv6;
  // modbus_new_tcp takes only a dotted quad.
  ctx_ = modbus_new_tcp_pi(host.c_str(), std::to_string(port).c_str());
  if (ctx_ == nullptr) return Status::Fail("cannot create a Modbus context for " + where_);
  modbus_set_slave(ctx_, unit_id);
  const auto t = static_cast<std::uint32_t>(timeout_ms);
  modbus_set_response_timeout(ctx_, t / 1000, (t % 1000) * 1000);
  if (modbus_connect(ctx_) != 0) {
    const std::string why = modbus_strerror(errno);
    modbus_free(ctx_);
    ctx_ = nullptr;
    return Status::Fail("cannot connect to " + where_ + ": " + why);
  }
  return Status::Ok();
}

Result<PlcReply> PlcClient::read(WordOrder order) {
  if (ctx_ == nullptr) return Error{"not connected"};
  std::uint16_t r[kBlockCount];
  if (modbus_read_registers(ctx_, reg::kServerFirst, kBlockCount, r) != kBlockCount)
    return Error{"reading registers 100.." + std::to_string(reg::kMapSize - 1) + " from " + where_ +
                 ": " + modbus_strerror(errno)};
  return decode_reply(r, order);
}

Result<std::uint16_t> PlcClient::next_request_id() {
  auto now = read(WordOrder::kBig);
  if (!now) return Error{now.error()};
  return static_cast<std::uint16_t>(now->ack_id == 0xFFFF ? 1 : now->ack_id + 1);
}

Result<PlcReply> PlcClient::run(Command command, std::uint16_t argument, std::uint16_t request_id,
                                WordOrder order, int poll_ms, int timeout_ms) {
  return run_raw(static_cast<std::uint16_t>(command), argument, request_id, order, poll_ms,
                 timeout_ms);
}

Result<PlcReply> PlcClient::run_raw(std::uint16_t command, std::uint16_t argument,
                                    std::uint16_t request_id, WordOrder order, int poll_ms,
                                    int timeout_ms) {
  if (ctx_ == nullptr) return Error{"not connected"};
  if (request_id == 0) return Error{"request_id 0 never runs a command"};
  const std::uint16_t words[3] = {command, argument, request_id};
  if (modbus_write_registers(ctx_, reg::kCommand, 3, words) != 3)
    return Error{"writing registers 0..2 on " + where_ + ": " + modbus_strerror(errno)};
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    auto reply = read(order);
    if (!reply) return reply;
    if (reply->done_id == request_id) return reply;
    if (std::chrono::steady_clock::now() >= deadline)
      return Error{"request " + std::to_string(request_id) + " not done after " +
                   std::to_string(timeout_ms) + " ms (ack_id " + std::to_string(reply->ack_id) +
                   ", done_id " + std::to_string(reply->done_id) + ")"};
    std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms));
  }
}

}  // namespace labelpose::protocol
