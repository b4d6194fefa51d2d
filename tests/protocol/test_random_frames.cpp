// SPDX-License-Identifier: Apache-2.0
// Seeded random and mutated frames through MbapFramer, PlcProtocol and libmodbus's reply path.
#include <modbus/modbus.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <random>

#include "fake_daemon.hpp"
#include "protocol/mbap_framer.hpp"
#include "protocol/plc_protocol.hpp"

using namespace labelpose;
using namespace labelpose::protocol;

namespace {

/// A plausible request (FC3/6/16 at a random address) with one random mutation or none.
std::vector<std::uint8_t> random_frame(std::mt19937& rng) {
  auto byte = [&] { return static_cast<std::uint8_t>(rng() & 0xFF); };
  const std::uint8_t functions[] = {3, 6, 16, 4, 23, byte()};
  const std::uint8_t fc = functions[rng() % 6];
  const std::uint32_t spread[] = {4, 160, 65536};  // the writable registers, the map, anything
  const std::uint16_t address = static_cast<std::uint16_t>(rng() % spread[rng() % 3]);
  std::vector<std::uint8_t> pdu = {fc, static_cast<std::uint8_t>(address >> 8),
                                   static_cast<std::uint8_t>(address)};
  if (fc == 16) {
    const std::uint8_t count = static_cast<std::uint8_t>(rng() % 8);
    pdu.insert(pdu.end(), {0, count, static_cast<std::uint8_t>(2 * count)});
    for (int i = 0; i < 2 * count; ++i) pdu.push_back(rng() % 3 ? byte() : 0);
  } else {
    pdu.push_back(0);
    pdu.push_back(static_cast<std::uint8_t>(rng() % 130));
  }
  std::vector<std::uint8_t> adu = {byte(), byte(), 0, 0, 0, 0, byte()};  // any unit id
  adu.insert(adu.end(), pdu.begin(), pdu.end());
  const auto length = static_cast<std::uint16_t>(adu.size() - 6);
  adu[4] = static_cast<std::uint8_t>(length >> 8);
  adu[5] = static_cast<std::uint8_t>(length);
  switch (rng() % 6) {
    case 0:
      adu[rng() % adu.size()] = byte();
      break;  // flip one byte
    case 1:
      adu.resize(rng() % adu.size());
      break;  // truncate
    case 2:
      adu.push_back(byte());
      break;  // one byte too many
    default:
      break;
  }
  return adu;
}

}  // namespace

TEST_CASE("random frames never write outside 0..2 and never break the reply path", "[protocol]") {
  test::FakeDaemon daemon;
  ModbusOptions options;
  PlcProtocol protocol(options, daemon);
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", 1);
  REQUIRE(ctx != nullptr);
  int sv[2];
  REQUIRE(::socketpair(AF_UNIX, SOCK_STREAM, 0, sv) == 0);
  modbus_set_socket(ctx, sv[0]);
  modbus_mapping_t mapping{};
  mapping.nb_registers = reg::kMapSize;
  mapping.tab_registers = protocol.registers().data();

  std::mt19937 rng(20261214);
  int frames = 0, replies = 0, exceptions = 0, closes = 0;
  for (int round = 0; round < 3000; ++round) {
    MbapFramer framer;
    const auto bytes = random_frame(rng);
    framer.feed(bytes);
    const auto next = framer.next();
    if (next != MbapFramer::Next::kFrame) {
      closes += next == MbapFramer::Next::kMalformed;
      continue;
    }
    ++frames;
    std::uint8_t adu[kMaxAduBytes] = {};
    std::copy(framer.frame().begin(), framer.frame().end(), adu);
    const auto verdict = protocol.handle_request(framer.frame(), ClientAccess::kReadWrite);
    if (verdict.action == RequestVerdict::Action::kClose) {
      ++closes;
      continue;
    }
    const int sent = verdict.action == RequestVerdict::Action::kReply
                         ? modbus_reply(ctx, adu, static_cast<int>(framer.frame().size()), &mapping)
                         : modbus_reply_exception(ctx, adu, verdict.exception_code);
    REQUIRE(sent > 0);
    std::uint8_t answer[512];
    REQUIRE(::recv(sv[1], answer, sizeof answer, 0) == sent);
    // The reply carries the request's transaction id; an exception sets bit 7 of the function.
    CHECK(answer[0] == adu[0]);
    CHECK(answer[1] == adu[1]);
    const bool is_exception = (answer[7] & 0x80) != 0;
    CHECK(is_exception == (verdict.action == RequestVerdict::Action::kException));
    (is_exception ? exceptions : replies) += 1;
    // Nothing a PLC sends may land in the reserved range or move the heartbeat.
    const auto r = protocol.registers();
    REQUIRE(std::all_of(r.begin() + reg::kPlcWritableEnd, r.begin() + reg::kServerFirst,
                        [](auto w) { return w == 0; }));
    REQUIRE(r[reg::kHeartbeat] == 0);
  }
  // The generator must reach every branch for the test to mean anything.
  CHECK(replies > 100);
  CHECK(exceptions > 100);
  CHECK(closes > 100);
  CHECK(protocol.commands() > 10);
  ::close(sv[1]);
  modbus_free(ctx);  // frees only; the socket is ours to close
  ::close(sv[0]);
}
