// SPDX-License-Identifier: Apache-2.0
// PlcServer over real TCP on 127.0.0.1 with libmodbus clients and raw sockets.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <cstring>
#include <thread>

#include "fake_daemon.hpp"

using namespace labelpose;
using namespace labelpose::protocol;
using test::Client;
using test::FakeDaemon;

namespace {

float f32(const std::vector<std::uint16_t>& block100, std::uint16_t address) {
  return decode_f32(&block100[address - 100], WordOrder::kBig);
}

/// A raw TCP connection for sending what no Modbus client would.
class RawSocket {
 public:
  explicit RawSocket(int port) : fd_(::socket(AF_INET, SOCK_STREAM, 0)) {
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<std::uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
  }
  ~RawSocket() { ::close(fd_); }
  bool connected() const { return connected_; }
  void send(const std::vector<std::uint8_t>& bytes) {
    REQUIRE(::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) ==
            static_cast<ssize_t>(bytes.size()));
  }
  /// True when the server closed the connection within `timeout_ms` (no data expected).
  bool closed_by_peer(int timeout_ms) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) return false;
    std::uint8_t b[64];
    return ::recv(fd_, b, sizeof b, 0) <= 0;
  }

 private:
  int fd_;
  bool connected_ = false;
};

template <typename Pred>
bool eventually(Pred pred, int timeout_ms = 10000) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return pred();
}

}  // namespace

TEST_CASE("server: LOCATE, SELECT, BAD_INDEX, BAD_COMMAND over libmodbus", "[protocol][net]") {
  FakeDaemon daemon;
  PlcServer server(protocol::test::loopback_options(), daemon);
  REQUIRE(server.start().ok());
  REQUIRE(server.bound_port() > 0);
  daemon.run_auto(server, 3);
  Client plc(server.bound_port());
  REQUIRE(plc.connected());

  auto r = plc.run(1, 0, 41);
  REQUIRE(r.size() == 58);
  CHECK(r[1] == 41);  // ack_id
  CHECK(status_name(r[3]) == "OK");
  CHECK(r[4] == 3);
  CHECK(decode_u32(&r[6], WordOrder::kBig) == 1041);
  CHECK(decode_u32(&r[8], WordOrder::kBig) == 7);
  CHECK(f32(r, 110) == 1.0f);
  CHECK(f32(r, 112) == 2.0f);
  CHECK(f32(r, 114) == 500.0f);
  CHECK(r[47] == 41);  // captured_id

  r = plc.run(2, 1, 42);
  REQUIRE(r.size() == 58);
  CHECK(status_name(r[3]) == "OK");
  CHECK(r[5] == 1);
  CHECK(f32(r, 110) == 101.0f);
  CHECK(f32(r, 134) == Approx(90.0));

  r = plc.run(2, 3, 43);
  REQUIRE(r.size() == 58);
  CHECK(status_name(r[3]) == "BAD_INDEX");

  r = plc.run(9, 0, 44);
  REQUIRE(r.size() == 58);
  CHECK(status_name(r[3]) == "BAD_COMMAND");

  // Writes to the server's registers are refused with ILLEGAL DATA ADDRESS (exception 02).
  CHECK(plc.write(102, {44}) == EMBXILADD);
  CHECK(plc.write_single(100, 1) == EMBXILADD);
  CHECK(plc.read(102, 1) == std::vector<std::uint16_t>{44});
  // The same id again does nothing: no new LOCATE reaches the daemon.
  const auto commands = server.counters().commands;
  REQUIRE(plc.write(0, {1, 0, 44}) == 0);
  CHECK(plc.read(101, 3) ==
        std::vector<std::uint16_t>{44, 44, static_cast<std::uint16_t>(PlcStatus::kBadCommand)});
  CHECK(server.counters().commands == commands);
  server.stop();
  CHECK(server.counters().clients == 0);
}

TEST_CASE("server: heartbeat counts seconds", "[protocol][net]") {
  FakeDaemon daemon;
  PlcServer server(protocol::test::loopback_options(), daemon);
  REQUIRE(server.start().ok());
  Client hmi(server.bound_port());
  REQUIRE(hmi.connected());
  const auto first = hmi.read(100, 1);
  REQUIRE(first.size() == 1);
  std::vector<std::uint16_t> later;
  CHECK(eventually([&] {
    later = hmi.read(100, 1);
    return !later.empty() && later[0] >= first[0] + 2;
  }));
  REQUIRE(later.size() == 1);
  CHECK(later[0] - first[0] < 10);  // +1 per second, not per request
}

TEST_CASE("server: 20 clients at once, readers never see a result under the wrong done_id",
          "[protocol][net]") {
  FakeDaemon daemon;
  auto options = protocol::test::loopback_options();
  options.max_clients = 24;
  PlcServer server(options, daemon);
  REQUIRE(server.start().ok());
  daemon.run_auto(server, 2);

  constexpr int kReaders = 19;
  std::vector<std::unique_ptr<Client>> readers;
  for (int i = 0; i < kReaders; ++i) {
    readers.push_back(std::make_unique<Client>(server.bound_port()));
    REQUIRE(readers.back()->connected());
  }
  Client plc(server.bound_port());
  REQUIRE(plc.connected());
  REQUIRE(eventually([&] { return server.counters().clients == kReaders + 1; }));

  std::atomic<bool> done{false};
  std::atomic<int> inconsistent{0}, failed_reads{0}, reads{0};
  std::vector<std::thread> threads;
  for (auto& reader : readers) {
    threads.emplace_back([&, c = reader.get()] {
      while (!done) {
        const auto r = c->read(100, 58);
        if (r.empty()) {
          ++failed_reads;
          continue;
        }
        ++reads;
        // Every OK result of this daemon carries frame_seq = request id + 1000.
        if (r[2] != 0 && status_name(r[3]) == "OK" &&
            (decode_u32(&r[6], WordOrder::kBig) != r[2] + 1000u || f32(r, 110) != 1.0f)) {
          if (inconsistent++ == 0)
            WARN("done " << r[2] << " seq " << decode_u32(&r[6], WordOrder::kBig) << " x "
                         << f32(r, 110) << " count " << r[4]);
        }
      }
    });
  }
  int ok = 0;
  for (std::uint16_t id = 1; id <= 60; ++id) {
    const auto r = plc.run(1, 0, id);
    if (r.size() == 58 && status_name(r[3]) == "OK" && r[4] == 2) ++ok;
  }
  done = true;
  for (auto& t : threads) t.join();
  CHECK(ok == 60);
  CHECK(reads > kReaders);
  CHECK(failed_reads == 0);
  CHECK(inconsistent == 0);
  CHECK(server.counters().clients == kReaders + 1);
}

TEST_CASE("server: max_clients refuses one more", "[protocol][net]") {
  FakeDaemon daemon;
  auto options = protocol::test::loopback_options();
  options.max_clients = 2;
  PlcServer server(options, daemon);
  REQUIRE(server.start().ok());
  Client a(server.bound_port()), b(server.bound_port());
  REQUIRE(a.read(100, 1).size() == 1);
  REQUIRE(b.read(100, 1).size() == 1);
  Client c(server.bound_port());
  CHECK(c.read(100, 1).empty());
  CHECK(server.counters().rejected == 1);
  CHECK(a.read(100, 1).size() == 1);
}

TEST_CASE("server: idle clients time out, busy ones stay", "[protocol][net]") {
  FakeDaemon daemon;
  auto options = protocol::test::loopback_options();
  options.idle_timeout_s = 1;
  PlcServer server(options, daemon);
  REQUIRE(server.start().ok());
  Client idle(server.bound_port()), busy(server.bound_port());
  REQUIRE(idle.read(100, 1).size() == 1);
  REQUIRE(busy.read(100, 1).size() == 1);
  for (int i = 0; i < 25; ++i) {
    REQUIRE(busy.read(100, 1).size() == 1);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  CHECK(server.counters().idle_timeouts >= 1);
  CHECK(idle.read(100, 1).empty());
  CHECK(busy.read(100, 1).size() == 1);
}

TEST_CASE("server: IP allowlist and read-only clients", "[protocol][net]") {
  FakeDaemon daemon;
  SECTION("a peer not on the list is closed at once") {
    auto options = protocol::test::loopback_options();
    options.allow = {"10.9.9.9"};
    PlcServer server(options, daemon);
    REQUIRE(server.start().ok());
    Client outsider(server.bound_port());
    CHECK(outsider.read(100, 1).empty());
    CHECK(eventually([&] { return server.counters().rejected == 1; }));
    CHECK(server.counters().requests == 0);
  }
  SECTION("a CIDR block admits the peer") {
    auto options = protocol::test::loopback_options();
    options.allow = {"127.0.0.0/8"};
    PlcServer server(options, daemon);
    REQUIRE(server.start().ok());
    Client insider(server.bound_port());
    CHECK(insider.read(100, 1).size() == 1);
    CHECK(insider.write(0, {5, 0, 1}) == 0);
  }
  SECTION("a read-only peer reads, its writes are refused with exception 01") {
    auto options = protocol::test::loopback_options();
    options.allow = {"10.9.9.9"};
    options.readonly_allow = {"127.0.0.1"};
    PlcServer server(options, daemon);
    REQUIRE(server.start().ok());
    Client hmi(server.bound_port());
    CHECK(hmi.read(100, 58).size() == 58);
    CHECK(hmi.write(0, {1, 0, 1}) == EMBXILFUN);
    CHECK(hmi.write_single(2, 1) == EMBXILFUN);
    CHECK(hmi.read(0, 3) == std::vector<std::uint16_t>{0, 0, 0});
    CHECK(server.counters().refused_writes == 2);
    CHECK(server.counters().commands == 0);
  }
}

TEST_CASE("server: a malformed frame closes only that connection", "[protocol][net]") {
  FakeDaemon daemon;
  auto options = protocol::test::loopback_options();
  options.idle_timeout_s = 2;
  PlcServer server(options, daemon);
  REQUIRE(server.start().ok());
  daemon.run_auto(server, 1);
  Client plc(server.bound_port());
  REQUIRE(plc.run(1, 0, 1).size() == 58);

  RawSocket truncated(server.bound_port());
  RawSocket garbage(server.bound_port());
  RawSocket wrong_length(server.bound_port());
  REQUIRE(truncated.connected());
  REQUIRE(garbage.connected());
  REQUIRE(wrong_length.connected());

  truncated.send({0x00, 0x01, 0x00});  // half an MBAP header, then silence
  garbage.send({'G', 'E', 'T', ' ', '/', ' ', 'H', 'T', 'T', 'P', '/', '1', '.', '0', '\r', '\n'});
  // MBAP length 4 = unit + 3 PDU bytes, but an FC3 request needs 5 PDU bytes.
  wrong_length.send({0x00, 0x07, 0x00, 0x00, 0x00, 0x04, 0x01, 0x03, 0x00, 0x64});
  CHECK(garbage.closed_by_peer(5000));
  CHECK(wrong_length.closed_by_peer(5000));

  // The half-sent frame does not hold up anyone else: the PLC's handshakes go on at once.
  for (std::uint16_t id = 2; id < 12; ++id) {
    const auto r = plc.run(1, 0, id);
    REQUIRE(r.size() == 58);
    CHECK(status_name(r[3]) == "OK");
  }
  CHECK(server.counters().malformed_frames == 2);
  CHECK_FALSE(truncated.closed_by_peer(0));
  // ...and it is closed by the idle timeout in the end, while the PLC, which keeps talking,
  // stays connected.
  bool truncated_closed = false;
  for (int i = 0; i < 40 && !truncated_closed; ++i) {
    REQUIRE(plc.read(102, 1).size() == 1);
    truncated_closed = truncated.closed_by_peer(200);
  }
  CHECK(truncated_closed);
  CHECK(server.counters().idle_timeouts == 1);
  CHECK(plc.read(102, 1).size() == 1);
}

TEST_CASE("server: camera error is immediate and sticky until cleared", "[protocol][net]") {
  FakeDaemon daemon;
  PlcServer server(protocol::test::loopback_options(), daemon);
  REQUIRE(server.start().ok());
  daemon.run_auto(server, 1);
  Client plc(server.bound_port());
  server.set_camera_error(true);
  REQUIRE(eventually([&] {
    const auto f = plc.read(149, 1);
    return !f.empty() && (f[0] & kFlagCameraError);
  }));
  auto r = plc.run(1, 0, 1);
  REQUIRE(r.size() == 58);
  CHECK(status_name(r[3]) == "CAMERA_ERROR");
  server.set_camera_error(false);
  server.set_recipe(12);
  REQUIRE(eventually([&] { return plc.read(149, 1) == std::vector<std::uint16_t>{0}; }));
  r = plc.run(1, 0, 2);
  REQUIRE(r.size() == 58);
  CHECK(status_name(r[3]) == "OK");
  CHECK(r[48] == 12);
}

TEST_CASE("server: a busy port is reported with its address", "[protocol][net]") {
  FakeDaemon daemon;
  PlcServer first(protocol::test::loopback_options(), daemon);
  REQUIRE(first.start().ok());
  auto options = protocol::test::loopback_options();
  options.port = first.bound_port();
  PlcServer second(options, daemon);
  const auto st = second.start();
  REQUIRE_FALSE(st.ok());
  CHECK(st.error().find(std::to_string(first.bound_port())) != std::string::npos);
  auto invalid = protocol::test::loopback_options();
  invalid.port = -3;
  PlcServer third(invalid, daemon);
  CHECK_FALSE(third.start().ok());
}

TEST_CASE("server: stop is idempotent and posts after stop are harmless", "[protocol][net]") {
  FakeDaemon daemon;
  PlcServer server(protocol::test::loopback_options(), daemon);
  server.set_recipe(3);  // before start: applied once the thread runs
  REQUIRE(server.start().ok());
  Client hmi(server.bound_port());
  REQUIRE(eventually([&] { return hmi.read(148, 1) == std::vector<std::uint16_t>{3}; }));
  server.stop();
  server.stop();
  CHECK(hmi.read(100, 1).empty());
  LocateOutcome late;
  late.request_id = 1;
  server.publish_outcome(late);
  server.set_camera_error(true);
  CHECK(server.counters().clients == 0);
}
