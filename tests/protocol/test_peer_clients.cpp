// SPDX-License-Identifier: Apache-2.0
// PlcServer against clients we did not write (pymodbus, mbpoll) and against `labelpose trigger`.
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "fake_daemon.hpp"
#include "protocol/plc_client.hpp"

using namespace labelpose;
using namespace labelpose::protocol;
using test::FakeDaemon;

namespace {

struct Run {
  int exit_code = -1;
  std::string out;
};

/// Runs a shell command, capturing stdout (stderr goes to the test log).
Run run(const std::string& command) {
  Run r;
  FILE* p = ::popen(command.c_str(), "r");
  REQUIRE(p != nullptr);
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, p)) > 0) r.out.append(buffer, n);
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

ModbusOptions local_options() {
  ModbusOptions o;
  o.listen = "127.0.0.1";
  o.port = 0;
  return o;
}

std::string labelpose_binary() {
  const std::string path = LABELPOSE_BINARY_DIR "/bin/labelpose";
  INFO("these tests need the labelpose executable: build target 'labelpose' first");
  REQUIRE(std::filesystem::exists(path));
  return path;
}

}  // namespace

TEST_CASE("peer: pymodbus runs the handshake and reads the block", "[protocol][net][peer]") {
  REQUIRE(std::filesystem::exists("/usr/bin/python3"));
  FakeDaemon daemon;
  PlcServer server(local_options(), daemon);
  REQUIRE(server.start().ok());
  daemon.run_auto(server, 2);
  const std::string script = LABELPOSE_SOURCE_DIR "/tests/protocol/pymodbus_handshake.py";
  const auto r =
      run("/usr/bin/python3 " + script + " " + std::to_string(server.bound_port()) + " 321");
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["write_100_exception"] == 2);
  CHECK(j["done_id"] == 321);
  CHECK(j["ack_id"] == 321);
  CHECK(j["status"] == 0);
  CHECK(j["label_count"] == 2);
  CHECK(j["frame_seq"] == 1321);
  CHECK(j["centroid_mm"][0] == 1.0);
  CHECK(j["centroid_mm"][2] == 500.0);
  CHECK(j["z_axis"][2] == 1.0);
  CHECK(j["matches"] == 30);
  CHECK(j["size_mm"][0] == 60.0);
}

TEST_CASE("peer: mbpoll writes 0..2 in one request and reads done_id", "[protocol][net][peer]") {
  REQUIRE(std::filesystem::exists("/usr/bin/mbpoll"));
  FakeDaemon daemon;
  PlcServer server(local_options(), daemon);
  REQUIRE(server.start().ok());
  daemon.run_auto(server, 1);
  const std::string base =
      "mbpoll -m tcp -p " + std::to_string(server.bound_port()) + " -a 1 -t 4 -0 -1 ";
  // -0: 0-based addresses like the register map. Three values: one FC16 request.
  const auto w = run(base + "-r 0 127.0.0.1 1 0 77 2>&1");
  INFO(w.out);
  REQUIRE(w.exit_code == 0);
  std::string out;
  for (int i = 0; i < 100; ++i) {
    out = run(base + "-r 102 -c 2 127.0.0.1 2>&1").out;
    if (out.find("[102]: \t77") != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  INFO(out);
  CHECK(out.find("[102]: \t77") != std::string::npos);
  CHECK(out.find("[103]: \t0") != std::string::npos);
  // The centroid as floats, high word first (-B), as docs/modbus.md shows it.
  const auto floats = run(base + "-t 4:float -B -r 110 -c 3 127.0.0.1 2>&1");
  INFO(floats.out);
  CHECK(floats.exit_code == 0);
  CHECK(floats.out.find("[114]: \t500") != std::string::npos);
  // A write into the server's block is refused.
  const auto refused = run(base + "-r 102 127.0.0.1 5 2>&1");
  INFO(refused.out);
  CHECK(refused.exit_code != 0);
  CHECK(refused.out.find("Illegal data address") != std::string::npos);
}

TEST_CASE("peer: labelpose trigger prints the pose as JSON and exits by status",
          "[protocol][net][peer]") {
  const std::string exe = labelpose_binary();
  FakeDaemon daemon;
  daemon.add_recipe(2);
  PlcServer server(local_options(), daemon);
  REQUIRE(server.start().ok());
  daemon.run_auto(server, 3);
  const std::string base =
      exe + " trigger --host 127.0.0.1 --port " + std::to_string(server.bound_port());

  auto r = run(base);
  REQUIRE(r.exit_code == 0);
  auto j = nlohmann::json::parse(r.out);
  CHECK(j["status"] == "OK");
  CHECK(j["command"] == "LOCATE");
  CHECK(j["label_count"] == 3);
  CHECK(j["centroid_mm"][1] == 2.0);
  CHECK(j["size_mm"][1] == 40.0);
  CHECK(j["quaternion_wxyz"][0] == 1.0);
  const int first_id = j["request_id"];

  r = run(base + " --select 1");
  REQUIRE(r.exit_code == 0);
  j = nlohmann::json::parse(r.out);
  CHECK(j["request_id"] == first_id + 1);
  CHECK(j["result_index"] == 1);
  CHECK(j["centroid_mm"][0] == 101.0);
  CHECK(j["euler"][0] == Approx(90.0));

  // A name works as well as an address.
  r = run(exe + " trigger --host localhost --port " + std::to_string(server.bound_port()) +
          " --select 0");
  CHECK(r.exit_code == 0);
  r = run(base + " --select 7");
  CHECK(r.exit_code == 1);
  CHECK(nlohmann::json::parse(r.out)["status"] == "BAD_INDEX");
  r = run(base + " --command 9");
  CHECK(r.exit_code == 1);
  CHECK(nlohmann::json::parse(r.out)["status"] == "BAD_COMMAND");
  r = run(base + " --recipe 2");
  CHECK(r.exit_code == 0);
  CHECK(nlohmann::json::parse(r.out)["recipe"] == 2);
  r = run(base + " --recipe 5");
  CHECK(r.exit_code == 1);

  CHECK(run(base + " --select 1 --reset").exit_code == 2);
  CHECK(run(base + " --port 0").exit_code == 2);
  CHECK(run(base + " --bogus 1").exit_code == 2);
  server.stop();
  CHECK(run(base + " --timeout-ms 500 2>/dev/null").exit_code == 2);  // nothing listening
}

TEST_CASE("peer: labelpose trigger decodes little word order", "[protocol][net][peer]") {
  const std::string exe = labelpose_binary();
  FakeDaemon daemon;
  auto options = local_options();
  options.word_order = WordOrder::kLittle;
  PlcServer server(options, daemon);
  REQUIRE(server.start().ok());
  daemon.run_auto(server, 1);
  const std::string base = exe + " trigger --port " + std::to_string(server.bound_port());
  auto j = nlohmann::json::parse(run(base + " --word-order little").out);
  CHECK(j["centroid_mm"][2] == 500.0);
  CHECK(j["frame_seq"] == 1000 + j["request_id"].get<int>());
  j = nlohmann::json::parse(run(base + " --word-order big").out);
  CHECK(j["centroid_mm"][2] != 500.0);
}

TEST_CASE("PlcClient: a timeout names the request and the ids it saw", "[protocol][net]") {
  FakeDaemon daemon;  // manual: never answers the LOCATE
  PlcServer server(local_options(), daemon);
  REQUIRE(server.start().ok());
  PlcClient client;
  REQUIRE(client.connect("127.0.0.1", server.bound_port(), 1, 2000).ok());
  auto id = client.next_request_id();
  REQUIRE(id.ok());
  CHECK(*id == 1);
  auto r = client.run(Command::kLocate, 0, *id, WordOrder::kBig, 5, 300);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().find("request 1 not done") != std::string::npos);
  CHECK(r.error().find("ack_id 1") != std::string::npos);
  CHECK(daemon.wait_locate() == std::optional<std::uint16_t>(1));
  auto next = client.next_request_id();
  REQUIRE(next.ok());
  CHECK(*next == 2);
}
