// SPDX-License-Identifier: Apache-2.0
// Issue 7's network security over real TCP: bind address, allowlists told apart by the peer's
// source address (127.0.0.0/8 is all loopback, so a client can come from 127.0.0.2 without
// touching the machine's interfaces), and a half-sent frame that must not hold a slot for ever.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cerrno>
#include <chrono>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "fake_daemon.hpp"
#include "protocol/plc_protocol.hpp"

using namespace labelpose;
using namespace labelpose::protocol;

namespace {

sockaddr_in ipv4(const char* address, int port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  REQUIRE(::inet_pton(AF_INET, address, &a.sin_addr) == 1);
  return a;
}

/// A TCP peer with a chosen source address, speaking raw Modbus TCP.
class Peer {
 public:
  Peer(const char* source, const char* destination, int port)
      : fd_(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0)) {
    REQUIRE(fd_ >= 0);
    const sockaddr_in from = ipv4(source, 0);
    REQUIRE(::bind(fd_, reinterpret_cast<const sockaddr*>(&from), sizeof from) == 0);
    const sockaddr_in to = ipv4(destination, port);
    connected_ = ::connect(fd_, reinterpret_cast<const sockaddr*>(&to), sizeof to) == 0;
    connect_errno_ = connected_ ? 0 : errno;
  }
  ~Peer() { ::close(fd_); }
  Peer(const Peer&) = delete;
  Peer& operator=(const Peer&) = delete;

  [[nodiscard]] bool connected() const { return connected_; }
  [[nodiscard]] int connect_errno() const { return connect_errno_; }

  bool send(const std::vector<std::uint8_t>& bytes) {
    return ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) ==
           static_cast<ssize_t>(bytes.size());
  }
  /// One reply frame within 3 s; nullopt when the server closed the connection or stayed silent.
  std::optional<std::vector<std::uint8_t>> receive() {
    std::vector<std::uint8_t> reply;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
    while (std::chrono::steady_clock::now() < deadline) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      std::uint8_t b[300];
      const ssize_t n = ::recv(fd_, b, sizeof b, 0);
      if (n <= 0) return std::nullopt;
      reply.insert(reply.end(), b, b + n);
      if (reply.size() >= 6 && reply.size() >= 6u + ((reply[4] << 8) | reply[5])) return reply;
    }
    return std::nullopt;
  }
  /// True when the server closes the connection within `timeout_ms`.
  bool closed_by_server(int timeout_ms) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) <= 0) return false;
    std::uint8_t b[64];
    return ::recv(fd_, b, sizeof b, 0) <= 0;
  }
  std::optional<std::vector<std::uint8_t>> transact(const std::vector<std::uint8_t>& adu) {
    if (!send(adu)) return std::nullopt;
    return receive();
  }

 private:
  int fd_;
  bool connected_ = false;
  int connect_errno_ = 0;
};

std::vector<std::uint8_t> read_request(std::uint16_t address, std::uint16_t count) {
  return {0,
          1,
          0,
          0,
          0,
          6,
          1,
          3,
          static_cast<std::uint8_t>(address >> 8),
          static_cast<std::uint8_t>(address),
          static_cast<std::uint8_t>(count >> 8),
          static_cast<std::uint8_t>(count)};
}

/// FC16 of command, argument, request_id to registers 0..2.
std::vector<std::uint8_t> command_request(std::uint16_t command, std::uint16_t id) {
  return {0,
          2,
          0,
          0,
          0,
          13,
          1,
          16,
          0,
          0,
          0,
          3,
          6,
          static_cast<std::uint8_t>(command >> 8),
          static_cast<std::uint8_t>(command),
          0,
          0,
          static_cast<std::uint8_t>(id >> 8),
          static_cast<std::uint8_t>(id)};
}

ModbusOptions options_on(const char* listen) {
  ModbusOptions o;
  o.listen = listen;
  o.port = 0;
  return o;
}

}  // namespace

TEST_CASE("security: modbus.listen binds only the configured address", "[protocol][net]") {
  test::FakeDaemon daemon;
  SECTION("127.0.0.1 does not answer on 127.0.0.2") {
    PlcServer server(options_on("127.0.0.1"), daemon);
    REQUIRE(server.start().ok());
    Peer local("127.0.0.1", "127.0.0.1", server.bound_port());
    REQUIRE(local.connected());
    CHECK(local.transact(read_request(100, 1)).has_value());
    Peer other("127.0.0.2", "127.0.0.2", server.bound_port());
    CHECK_FALSE(other.connected());
    CHECK(other.connect_errno() == ECONNREFUSED);
  }
  SECTION("0.0.0.0 answers on every local address") {
    PlcServer server(options_on("0.0.0.0"), daemon);
    REQUIRE(server.start().ok());
    Peer other("127.0.0.2", "127.0.0.2", server.bound_port());
    REQUIRE(other.connected());
    CHECK(other.transact(read_request(100, 1)).has_value());
  }
}

TEST_CASE("security: allow and readonly_allow by the peer's source address", "[protocol][net]") {
  test::FakeDaemon daemon;
  auto options = options_on("127.0.0.1");
  options.allow = {"127.0.0.2"};              // the PLC
  options.readonly_allow = {"127.0.0.3/32"};  // an HMI
  PlcServer server(options, daemon);
  REQUIRE(server.start().ok());
  const int port = server.bound_port();

  Peer stranger("127.0.0.1", "127.0.0.1", port);
  // The connection is accepted by the kernel and closed by the server before any request.
  CHECK(stranger.closed_by_server(3000));
  CHECK(server.counters().rejected == 1);

  Peer hmi("127.0.0.3", "127.0.0.1", port);
  const auto read = hmi.transact(read_request(100, 10));
  REQUIRE(read.has_value());
  CHECK((*read)[7] == 3);
  const auto refused = hmi.transact(command_request(1, 7));
  REQUIRE(refused.has_value());
  CHECK((*refused)[7] == (16 | 0x80));
  CHECK((*refused)[8] == kIllegalFunction);

  Peer plc("127.0.0.2", "127.0.0.1", port);
  const auto written = plc.transact(command_request(1, 8));
  REQUIRE(written.has_value());
  CHECK((*written)[7] == 16);
  const auto locate = daemon.wait_locate();
  REQUIRE(locate.has_value());
  CHECK(*locate == 8);  // the HMI's id 7 never reached the daemon
  CHECK(server.counters().commands == 1);
  CHECK(server.counters().refused_writes == 1);
}

TEST_CASE("security: a half-sent frame does not hold a connection slot for ever",
          "[protocol][net]") {
  test::FakeDaemon daemon;
  auto options = options_on("127.0.0.1");
  options.max_clients = 1;
  options.idle_timeout_s = 1;
  PlcServer server(options, daemon);
  REQUIRE(server.start().ok());
  {
    Peer slow("127.0.0.1", "127.0.0.1", server.bound_port());
    REQUIRE(slow.connected());
    REQUIRE(slow.send({0, 1, 0, 0}));  // four bytes of a header, then silence
    // Served nothing, closed by the idle timeout (the server waits at most 1 s + one poll).
    CHECK(slow.closed_by_server(10000));
  }
  CHECK(server.counters().idle_timeouts == 1);
  // The slot is free again for the real PLC.
  Peer plc("127.0.0.1", "127.0.0.1", server.bound_port());
  REQUIRE(plc.connected());
  CHECK(plc.transact(read_request(100, 1)).has_value());
}
