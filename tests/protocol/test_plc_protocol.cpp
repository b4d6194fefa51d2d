// SPDX-License-Identifier: Apache-2.0
// The handshake state machine and frame checks, driven with hand-built frames (no sockets).
#include <catch2/catch.hpp>

#include "fake_daemon.hpp"
#include "protocol/mbap_framer.hpp"
#include "protocol/plc_protocol.hpp"

using namespace labelpose;
using namespace labelpose::protocol;
using Action = RequestVerdict::Action;

namespace {

std::vector<std::uint8_t> adu(std::uint8_t unit, const std::vector<std::uint8_t>& pdu) {
  const auto length = static_cast<std::uint16_t>(pdu.size() + 1);
  std::vector<std::uint8_t> a = {0x12,
                                 0x34,
                                 0,
                                 0,
                                 static_cast<std::uint8_t>(length >> 8),
                                 static_cast<std::uint8_t>(length & 0xFF),
                                 unit};
  a.insert(a.end(), pdu.begin(), pdu.end());
  return a;
}

std::vector<std::uint8_t> fc3(std::uint16_t address, std::uint16_t count) {
  return adu(1, {3, static_cast<std::uint8_t>(address >> 8), static_cast<std::uint8_t>(address),
                 static_cast<std::uint8_t>(count >> 8), static_cast<std::uint8_t>(count)});
}

std::vector<std::uint8_t> fc6(std::uint16_t address, std::uint16_t value) {
  return adu(1, {6, static_cast<std::uint8_t>(address >> 8), static_cast<std::uint8_t>(address),
                 static_cast<std::uint8_t>(value >> 8), static_cast<std::uint8_t>(value)});
}

std::vector<std::uint8_t> fc16(std::uint16_t address, const std::vector<std::uint16_t>& values) {
  std::vector<std::uint8_t> pdu = {
      16, static_cast<std::uint8_t>(address >> 8),  static_cast<std::uint8_t>(address),
      0,  static_cast<std::uint8_t>(values.size()), static_cast<std::uint8_t>(2 * values.size())};
  for (auto v : values) {
    pdu.push_back(static_cast<std::uint8_t>(v >> 8));
    pdu.push_back(static_cast<std::uint8_t>(v));
  }
  return adu(1, pdu);
}

struct Rig {
  test::FakeDaemon daemon;
  ModbusOptions options;
  PlcProtocol protocol{options, daemon};
  std::uint16_t r(std::uint16_t address) const { return protocol.registers()[address]; }
  RequestVerdict send(const std::vector<std::uint8_t>& frame,
                      ClientAccess access = ClientAccess::kReadWrite) {
    return protocol.handle_request(frame, access);
  }
  float f(std::uint16_t address) const {
    return decode_f32(&protocol.registers()[address], options.word_order);
  }
};

LocateOutcome outcome(std::uint16_t id, int labels) {
  LocateOutcome o;
  o.request_id = id;
  o.status = labels > 0 ? PlcStatus::kOk : PlcStatus::kNoLabel;
  for (int i = 0; i < labels; ++i) o.labels.push_back(test::make_label(i));
  o.frame_seq = 77;
  o.cycle_ms = 123;
  return o;
}

}  // namespace

TEST_CASE("LOCATE: ack at once, block and done_id only with the outcome", "[protocol]") {
  Rig rig;
  REQUIRE(rig.send(fc16(0, {1, 0, 5})).action == Action::kReply);
  CHECK(rig.daemon.wait_locate() == std::optional<std::uint16_t>(5));
  CHECK(rig.r(reg::kAckId) == 5);
  CHECK(rig.r(reg::kDoneId) == 0);
  CHECK(rig.r(reg::kServerFlags) == kFlagLocateRunning);

  rig.protocol.apply_captured(5);
  CHECK(rig.r(reg::kCapturedId) == 5);
  REQUIRE(rig.protocol.apply_outcome(outcome(5, 3)));
  CHECK(rig.r(reg::kDoneId) == 5);
  CHECK(rig.r(reg::kStatus) == 0);
  CHECK(rig.r(reg::kLabelCount) == 3);
  CHECK(rig.r(reg::kResultIndex) == 0);
  CHECK(decode_u32(&rig.protocol.registers()[reg::kFrameSeq], WordOrder::kBig) == 77);
  CHECK(decode_u32(&rig.protocol.registers()[reg::kCycleMs], WordOrder::kBig) == 123);
  CHECK(rig.f(reg::kCentroid) == 1.0f);
  CHECK(rig.f(reg::kCentroid + 4) == 500.0f);
  CHECK(rig.f(reg::kZAxis + 4) == 1.0f);
  CHECK(rig.f(reg::kLongSide) == 60.0f);
  CHECK(rig.r(reg::kMatches) == 30);
  CHECK(rig.f(reg::kQuaternion) == Approx(1.0));  // identity: w = 1
  CHECK(rig.r(reg::kServerFlags) == 0);
  // A late second outcome for the same id is not the running LOCATE any more.
  CHECK_FALSE(rig.protocol.apply_outcome(outcome(5, 1)));
  CHECK(rig.r(reg::kLabelCount) == 3);
}

TEST_CASE("the same request_id again does nothing, 0 never runs", "[protocol]") {
  Rig rig;
  rig.send(fc16(0, {5, 0, 9}));  // BAD_COMMAND, done at once
  CHECK(rig.r(reg::kDoneId) == 9);
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kBadCommand));
  CHECK(rig.protocol.commands() == 1);
  rig.send(fc16(0, {1, 0, 9}));
  CHECK(rig.protocol.commands() == 1);
  rig.send(fc6(2, 0));
  CHECK(rig.protocol.commands() == 1);
  rig.send(fc6(2, 9));  // back from 0 to the last id: still not new
  CHECK(rig.protocol.commands() == 1);
  // Command and argument written alone do not run anything either.
  rig.send(fc6(0, 1));
  rig.send(fc6(1, 0));
  CHECK(rig.protocol.commands() == 1);
  // FC6 on request_id alone uses the command already in register 0.
  rig.send(fc6(2, 10));
  CHECK(rig.protocol.commands() == 2);
  CHECK(rig.daemon.wait_locate() == std::optional<std::uint16_t>(10));
}

TEST_CASE("LOCATE while busy is BUSY on its ack, the running one still completes", "[protocol]") {
  Rig rig;
  rig.send(fc16(0, {1, 0, 1}));
  REQUIRE(rig.protocol.apply_outcome(outcome(1, 2)));
  rig.send(fc16(0, {1, 0, 2}));
  REQUIRE(rig.protocol.running_request() == 2);
  rig.send(fc16(0, {1, 0, 3}));
  CHECK(rig.r(reg::kAckId) == 3);
  CHECK(rig.r(reg::kDoneId) == 3);
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kBusy));
  // Request 1's labels must not show under done_id 3.
  CHECK(rig.r(reg::kLabelCount) == 0);
  CHECK(rig.f(reg::kCentroid) == 0.0f);
  // SELECT and RECIPE while busy are BUSY as well.
  rig.send(fc16(0, {2, 0, 4}));
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kBusy));
  REQUIRE(rig.protocol.apply_outcome(outcome(2, 1)));
  CHECK(rig.r(reg::kDoneId) == 2);
  CHECK(rig.r(reg::kLabelCount) == 1);
}

TEST_CASE("the handler refusing a LOCATE answers BUSY", "[protocol]") {
  Rig rig;
  rig.daemon.set_refuse_locate(true);
  rig.send(fc16(0, {1, 0, 1}));
  CHECK(rig.r(reg::kDoneId) == 1);
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kBusy));
  CHECK(rig.protocol.running_request() == 0);
}

TEST_CASE("SELECT pages the last LOCATE, a bad index is BAD_INDEX", "[protocol]") {
  Rig rig;
  rig.send(fc16(0, {2, 0, 1}));  // nothing located yet
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kBadIndex));
  rig.send(fc16(0, {1, 0, 2}));
  REQUIRE(rig.protocol.apply_outcome(outcome(2, 3)));
  rig.send(fc16(0, {2, 2, 3}));
  CHECK(rig.r(reg::kDoneId) == 3);
  CHECK(rig.r(reg::kStatus) == 0);
  CHECK(rig.r(reg::kResultIndex) == 2);
  CHECK(rig.r(reg::kLabelCount) == 3);
  CHECK(rig.f(reg::kCentroid) == 201.0f);
  CHECK(rig.r(reg::kMatches) == 32);
  rig.send(fc16(0, {2, 1, 4}));
  CHECK(rig.f(reg::kCentroid) == 101.0f);
  CHECK(rig.f(reg::kEuler) == Approx(90.0));  // label 1 is turned 90 deg about z: A = 90
  rig.send(fc16(0, {2, 3, 5}));
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kBadIndex));
  CHECK(rig.r(reg::kLabelCount) == 3);
  CHECK(rig.r(reg::kResultIndex) == 3);
  CHECK(rig.f(reg::kCentroid) == 0.0f);
  rig.send(fc16(0, {2, 0, 6}));  // paging still works after a bad index
  CHECK(rig.f(reg::kCentroid) == 1.0f);
}

TEST_CASE("NO_LABEL and failed outcomes clear the block", "[protocol]") {
  Rig rig;
  rig.send(fc16(0, {1, 0, 1}));
  REQUIRE(rig.protocol.apply_outcome(outcome(1, 2)));
  rig.send(fc16(0, {1, 0, 2}));
  REQUIRE(rig.protocol.apply_outcome(outcome(2, 0)));
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kNoLabel));
  CHECK(rig.r(reg::kLabelCount) == 0);
  CHECK(rig.f(reg::kCentroid) == 0.0f);
  rig.send(fc16(0, {2, 0, 3}));
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kBadIndex));
  rig.send(fc16(0, {1, 0, 4}));
  auto o = outcome(4, 0);
  o.status = PlcStatus::kPipelineError;
  REQUIRE(rig.protocol.apply_outcome(o));
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kPipelineError));
}

TEST_CASE("camera error, RESET and RECIPE", "[protocol]") {
  Rig rig;
  rig.daemon.add_recipe(3);
  rig.protocol.set_camera_error(true);
  CHECK(rig.r(reg::kServerFlags) == kFlagCameraError);
  rig.send(fc16(0, {1, 0, 1}));
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kCameraError));
  CHECK(rig.protocol.running_request() == 0);
  rig.send(fc16(0, {3, 0, 2}));
  CHECK(rig.daemon.resets() == 1);
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kCameraError));
  rig.protocol.set_camera_error(false);
  rig.send(fc16(0, {3, 0, 3}));
  CHECK(rig.r(reg::kStatus) == 0);
  CHECK(rig.r(reg::kDoneId) == 3);

  rig.send(fc16(0, {4, 7, 4}));
  CHECK(rig.r(reg::kStatus) == static_cast<std::uint16_t>(PlcStatus::kBadIndex));
  CHECK(rig.r(reg::kRecipe) == 0);
  rig.send(fc16(0, {4, 3, 5}));
  CHECK(rig.r(reg::kStatus) == 0);
  CHECK(rig.r(reg::kRecipe) == 3);

  // RESET abandons a LOCATE that never finished; its late outcome is dropped.
  rig.send(fc16(0, {1, 0, 6}));
  REQUIRE(rig.protocol.running_request() == 6);
  rig.send(fc16(0, {3, 0, 7}));
  CHECK(rig.protocol.running_request() == 0);
  CHECK_FALSE(rig.protocol.apply_outcome(outcome(6, 2)));
  CHECK(rig.r(reg::kDoneId) == 7);
  CHECK(rig.r(reg::kLabelCount) == 0);
}

TEST_CASE("writes outside 0..2 and writes by read-only clients are refused", "[protocol]") {
  Rig rig;
  auto v = rig.send(fc6(100, 1));
  CHECK(v.action == Action::kException);
  CHECK(v.exception_code == kIllegalDataAddress);
  v = rig.send(fc16(101, {7, 7}));
  CHECK(v.exception_code == kIllegalDataAddress);
  v = rig.send(fc16(1, {0, 5, 5}));  // 1..3: crosses into the reserved range
  CHECK(v.exception_code == kIllegalDataAddress);
  CHECK(rig.r(reg::kAckId) == 0);
  CHECK(rig.r(reg::kRequestId) == 0);  // nothing of a refused write is applied
  v = rig.send(fc16(0, {1, 0, 5}), ClientAccess::kReadOnly);
  CHECK(v.exception_code == kIllegalFunction);
  CHECK(rig.protocol.commands() == 0);
  CHECK(rig.protocol.refused_writes() == 4);
  CHECK(rig.send(fc3(100, 58), ClientAccess::kReadOnly).action == Action::kReply);
  CHECK(rig.send(fc3(0, 158)).exception_code == kIllegalDataValue);  // more than 125
  CHECK(rig.send(fc3(150, 9)).exception_code == kIllegalDataAddress);
  CHECK(rig.send(fc3(0, 125)).action == Action::kReply);
  CHECK(rig.send(adu(1, {4, 0, 0, 0, 1})).exception_code == kIllegalFunction);
}

TEST_CASE("frames whose PDU disagrees with its function close the connection", "[protocol]") {
  Rig rig;
  CHECK(rig.send(adu(1, {3, 0, 100, 0})).action == Action::kClose);      // FC3 one byte short
  CHECK(rig.send(adu(1, {6, 0, 0, 0, 1, 9})).action == Action::kClose);  // FC6 one too many
  auto bad = fc16(0, {1, 0, 5});
  bad[7 + 5] = 8;  // byte count says 8, 6 follow
  CHECK(rig.send(adu(1, {bad.begin() + 7, bad.end()})).action == Action::kClose);
  auto wrong_length = fc3(100, 1);
  wrong_length[5] = 3;  // MBAP length disagrees with the bytes handed over
  CHECK(rig.send(wrong_length).action == Action::kClose);
  CHECK(rig.protocol.commands() == 0);
}

TEST_CASE("unit id is checked only when configured", "[protocol]") {
  Rig any;
  CHECK(any.send(adu(17, {3, 0, 100, 0, 1})).action == Action::kReply);
  test::FakeDaemon daemon;
  ModbusOptions options;
  options.unit_id = 1;
  PlcProtocol strict(options, daemon);
  CHECK(strict.handle_request(adu(1, {3, 0, 100, 0, 1}), ClientAccess::kReadWrite).action ==
        Action::kReply);
  CHECK(strict.handle_request(adu(2, {3, 0, 100, 0, 1}), ClientAccess::kReadWrite).exception_code ==
        kGatewayTargetFailed);
}

TEST_CASE("little word order reverses every 32-bit value", "[protocol]") {
  test::FakeDaemon daemon;
  ModbusOptions options;
  options.word_order = WordOrder::kLittle;
  PlcProtocol p(options, daemon);
  p.handle_request(fc16(0, {1, 0, 1}), ClientAccess::kReadWrite);
  REQUIRE(p.apply_outcome(outcome(1, 1)));
  const auto r = p.registers();
  CHECK(decode_f32(&r[reg::kCentroid + 4], WordOrder::kLittle) == 500.0f);
  CHECK(r[reg::kCentroid + 4] == 0x0000);  // 500.0f = 0x43FA0000: low word first
  CHECK(r[reg::kCentroid + 5] == 0x43FA);
  CHECK(decode_u32(&r[reg::kFrameSeq], WordOrder::kLittle) == 77);
}

TEST_CASE("the rotation convention chooses what 134..139 hold", "[protocol]") {
  LabelPose label = test::make_label(1);  // 90 deg about z
  std::array<std::uint16_t, reg::kMapSize> r{};
  write_label_block(r, &label, WordOrder::kBig, RotationConvention::kFanucWPR);
  CHECK(decode_f32(&r[reg::kEuler], WordOrder::kBig) == Approx(0.0).margin(1e-4));  // W
  CHECK(decode_f32(&r[reg::kEuler + 4], WordOrder::kBig) == Approx(90.0));          // R
  write_label_block(r, &label, WordOrder::kBig, RotationConvention::kRotationVector);
  CHECK(decode_f32(&r[reg::kEuler + 4], WordOrder::kBig) == Approx(M_PI / 2));  // rz, radians
  write_label_block(r, &label, WordOrder::kBig, RotationConvention::kQuaternion);
  CHECK(decode_f32(&r[reg::kEuler], WordOrder::kBig) == Approx(90.0));  // KUKA A stays
  CHECK(decode_f32(&r[reg::kQuaternion], WordOrder::kBig) == Approx(std::sqrt(0.5)));
  CHECK(decode_f32(&r[reg::kQuaternion + 6], WordOrder::kBig) == Approx(std::sqrt(0.5)));
  write_label_block(r, nullptr, WordOrder::kBig, RotationConvention::kKukaABC);
  CHECK(std::all_of(r.begin() + reg::kResultBlock, r.begin() + reg::kCapturedId,
                    [](auto w) { return w == 0; }));
}

TEST_CASE("MbapFramer: split frames, back-to-back frames, garbage", "[protocol]") {
  MbapFramer framer;
  const auto a = fc3(100, 3);
  const auto b = fc16(0, {1, 0, 1});
  std::vector<std::uint8_t> stream = a;
  stream.insert(stream.end(), b.begin(), b.end());
  framer.feed({stream.data(), 5});
  CHECK(framer.next() == MbapFramer::Next::kNeedMore);
  framer.feed({stream.data() + 5, stream.size() - 5});
  REQUIRE(framer.next() == MbapFramer::Next::kFrame);
  CHECK(std::vector<std::uint8_t>(framer.frame().begin(), framer.frame().end()) == a);
  REQUIRE(framer.next() == MbapFramer::Next::kFrame);
  CHECK(std::vector<std::uint8_t>(framer.frame().begin(), framer.frame().end()) == b);
  CHECK(framer.next() == MbapFramer::Next::kNeedMore);
  CHECK(framer.buffered() == 0);

  MbapFramer garbage;
  const std::uint8_t text[] = {'G', 'E', 'T', ' ', '/', ' '};
  garbage.feed(text);
  CHECK(garbage.next() == MbapFramer::Next::kMalformed);

  MbapFramer too_long;
  const std::uint8_t header[] = {0, 1, 0, 0, 0x01, 0x00};  // length 256 > 254
  too_long.feed(header);
  CHECK(too_long.next() == MbapFramer::Next::kMalformed);

  MbapFramer too_short;
  const std::uint8_t tiny[] = {0, 1, 0, 0, 0, 1, 1};  // length 1: unit id only, no function
  too_short.feed(tiny);
  CHECK(too_short.next() == MbapFramer::Next::kMalformed);
}
