// SPDX-License-Identifier: Apache-2.0
// Fuzz target: a PLC connection's bytes through MbapFramer, PlcProtocol and libmodbus's reply path.
//
// The input is a script. Its first byte picks the client's access (read-write / read-only) and
// whether the daemon refuses LOCATEs. Then each byte c is either
//   c < 0x80: the next c bytes arrive on the socket (fed to the framer, every frame handled), or
//   c >= 0x80: a daemon event: the running LOCATE's outcome (OK with 1..8 labels, NO_LABEL or an
//              error), its capture, the camera lost or back, or a heartbeat.
// Besides crashes, the target aborts when a rule the PLC relies on breaks: nothing outside 0..2
// is writable, a read-only client changes nothing, every reply goes out with the request's
// transaction id, and a result block under done_id with status OK is that LOCATE's own label.
#include <modbus/modbus.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>

#include "protocol/mbap_framer.hpp"
#include "protocol/plc_protocol.hpp"

using namespace labelpose;
using namespace labelpose::protocol;

namespace {

void require(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz_modbus: broken rule: %s\n", what);
  std::abort();
}

class Handler : public PlcHandler {
 public:
  bool refuse = false;
  bool on_locate(std::uint16_t) override { return !refuse; }
  bool on_recipe(std::uint16_t recipe_number) override { return recipe_number == 1; }
  void on_reset() override {}
};

/// Label `index` of `count` for LOCATE `id`: its centroid says whose it is.
LabelPose label_for(std::uint16_t id, int index, int count) {
  LabelPose p;
  p.centroid_mm = {static_cast<double>(id), static_cast<double>(index), static_cast<double>(count)};
  p.x_axis = {1, 0, 0};
  p.y_axis = {0, 1, 0};
  p.z_axis = {0, 0, 1};
  p.matches = 10 + index;
  p.score = 1.0;
  return p;
}

/// One socketpair for libmodbus to write replies into; made once, drained after each reply.
struct ReplyChannel {
  modbus_t* ctx = nullptr;
  int sv[2] = {-1, -1};
  ReplyChannel() {
    ctx = modbus_new_tcp("127.0.0.1", 1);
    if (ctx == nullptr || ::socketpair(AF_UNIX, SOCK_STREAM, 0, sv) != 0) std::abort();
    modbus_set_socket(ctx, sv[0]);
  }
};

void check_block(std::span<const std::uint16_t, reg::kMapSize> r) {
  if (r[reg::kStatus] != static_cast<std::uint16_t>(PlcStatus::kOk) || r[reg::kDoneId] == 0) return;
  // RESET and RECIPE end OK with an empty block; a LOCATE or SELECT shows a label.
  if (r[reg::kLabelCount] == 0) return;
  const float id = decode_f32(&r[reg::kCentroid], WordOrder::kBig);
  const float index = decode_f32(&r[reg::kCentroid + 2], WordOrder::kBig);
  const float count = decode_f32(&r[reg::kCentroid + 4], WordOrder::kBig);
  require(id >= 1, "an OK result block that no LOCATE published");
  require(index == r[reg::kResultIndex], "result_index disagrees with the block it describes");
  require(count == r[reg::kLabelCount], "label_count disagrees with the LOCATE's labels");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static ReplyChannel channel;
  if (size == 0) return 0;
  const ClientAccess access = (data[0] & 1) ? ClientAccess::kReadOnly : ClientAccess::kReadWrite;
  Handler handler;
  handler.refuse = (data[0] & 2) != 0;
  ModbusOptions options;
  options.unit_id = (data[0] & 4) ? 1 : 0;
  PlcProtocol protocol(options, handler);
  modbus_mapping_t mapping{};
  mapping.nb_registers = reg::kMapSize;
  mapping.tab_registers = protocol.registers().data();
  MbapFramer framer;
  std::uint16_t heartbeats = 0;
  bool camera_error = false;

  std::size_t pos = 1;
  while (pos < size) {
    const std::uint8_t c = data[pos++];
    if (c >= 0x80) {
      const std::uint16_t running = protocol.running_request();
      switch (c & 0x7) {
        case 0:
        case 1:
        case 2: {  // OK with 1..8 labels, or an empty OK (= NO_LABEL)
          LocateOutcome o;
          o.request_id = running;
          o.status = PlcStatus::kOk;
          const int count = c == 0x82 ? 0 : 1 + ((c >> 3) & 7);
          for (int i = 0; i < count; ++i) o.labels.push_back(label_for(running, i, count));
          o.frame_seq = c;
          protocol.apply_outcome(o);
          break;
        }
        case 3: {  // a failure, or a late outcome for some other id
          LocateOutcome o;
          o.request_id = (c & 0x8) ? static_cast<std::uint16_t>(running + 1) : running;
          o.status = (c & 0x10) ? PlcStatus::kCameraError : PlcStatus::kPipelineError;
          o.labels.push_back(label_for(0, 0, 1));  // must never be shown
          protocol.apply_outcome(o);
          break;
        }
        case 4:
          protocol.apply_captured(running);
          break;
        case 5:
          camera_error = !camera_error;
          protocol.set_camera_error(camera_error);
          break;
        case 6:
          protocol.heartbeat_tick();
          ++heartbeats;
          break;
        default:
          protocol.set_recipe(c);
          break;
      }
      check_block(protocol.registers());
      continue;
    }
    const std::size_t n = std::min<std::size_t>(c, size - pos);
    framer.feed({data + pos, n});
    pos += n;
    for (;;) {
      const auto next = framer.next();
      if (next == MbapFramer::Next::kNeedMore) break;
      if (next == MbapFramer::Next::kMalformed) {
        framer = MbapFramer{};  // the server closes the connection; the PLC reconnects
        break;
      }
      const auto frame = framer.frame();
      require(frame.size() >= kMbapHeaderBytes + 1 && frame.size() <= kMaxAduBytes,
              "the framer cut a frame outside 8..260 bytes");
      std::array<std::uint16_t, reg::kMapSize> before{};
      std::copy(protocol.registers().begin(), protocol.registers().end(), before.begin());
      std::uint8_t adu[kMaxAduBytes] = {};
      std::copy(frame.begin(), frame.end(), adu);
      const auto verdict = protocol.handle_request(frame, access);
      const auto r = protocol.registers();
      if (access == ClientAccess::kReadOnly)
        require(std::equal(r.begin(), r.end(), before.begin()), "a read-only client wrote");
      require(std::all_of(r.begin() + reg::kPlcWritableEnd, r.begin() + reg::kServerFirst,
                          [](std::uint16_t w) { return w == 0; }),
              "a write landed in 3..99");
      require(r[reg::kHeartbeat] == heartbeats, "a request moved the heartbeat");
      check_block(r);
      if (verdict.action == RequestVerdict::Action::kClose) {
        framer = MbapFramer{};
        break;
      }
      const int sent =
          verdict.action == RequestVerdict::Action::kReply
              ? modbus_reply(channel.ctx, adu, static_cast<int>(frame.size()), &mapping)
              : modbus_reply_exception(channel.ctx, adu, verdict.exception_code);
      require(sent > 0, "libmodbus could not reply to a request the protocol accepted");
      std::uint8_t answer[512];
      const ssize_t got = ::recv(channel.sv[1], answer, sizeof answer, 0);
      require(got == sent, "the reply was not one complete frame");
      require(answer[0] == adu[0] && answer[1] == adu[1], "reply without the transaction id");
      require(((answer[7] & 0x80) != 0) == (verdict.action == RequestVerdict::Action::kException),
              "exception bit disagrees with the verdict");
    }
  }
  return 0;
}
