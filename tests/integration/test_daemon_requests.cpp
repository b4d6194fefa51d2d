// SPDX-License-Identifier: Apache-2.0
// labelposed end to end: one log and journal line per request whoever answers it; SIGHUP of
// every section (modbus rebinds, cameras re-open, a bad file changes nothing).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "tests/integration/daemon_harness.hpp"

using namespace labelpose::itest;
using labelpose::protocol::PlcStatus;
using labelpose::protocol::WordOrder;
using std::chrono::milliseconds;
using std::chrono::seconds;

namespace {

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Replaces the first `from` in the file (which must be there).
void edit_file(const std::string& path, const std::string& from, const std::string& to) {
  std::string text = read_file(path);
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  text.replace(at, from.size(), to);
  std::ofstream(path) << text;
}

}  // namespace

TEST_CASE("every request gets one log line and one journal line, whoever answers it",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  const std::string flag = dir.file("camera-lost");
  DaemonProcess daemon(dir.path());
  REQUIRE(
      daemon.start(write_config(dir.path(), "d.yaml", "", "", "  lost_flag_file: " + flag + "\n")));
  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());

  // What each request must end as, and who answers it.
  std::map<int, std::pair<std::string, std::string>> expected;
  auto expect = [&](std::uint16_t id, PlcStatus s, const char* by) {
    expected[id] = {std::string(labelpose::protocol::status_name(s)), by};
  };
  const auto located = plc.run(kLocate, 0, 1);
  REQUIRE(located);
  REQUIRE(located->status == code(PlcStatus::kOk));
  expect(1, PlcStatus::kOk, "pipeline");
  REQUIRE(plc.run(kSelect, 1, 2)->status == code(PlcStatus::kOk));
  expect(2, PlcStatus::kOk, "modbus");
  REQUIRE(plc.run(kSelect, 9, 3)->status == code(PlcStatus::kBadIndex));
  expect(3, PlcStatus::kBadIndex, "modbus");
  REQUIRE(plc.run(9, 0, 4)->status == code(PlcStatus::kBadCommand));
  expect(4, PlcStatus::kBadCommand, "modbus");
  REQUIRE(plc.run(kRecipe, 5, 5)->status == code(PlcStatus::kBadIndex));
  expect(5, PlcStatus::kBadIndex, "modbus");
  REQUIRE(plc.run(kReset, 0, 6)->status == code(PlcStatus::kOk));
  expect(6, PlcStatus::kOk, "modbus");
  // A LOCATE while one runs: BUSY, decided by the Modbus server alone.
  REQUIRE(plc.send(kLocate, 0, 7));
  REQUIRE(plc.run(kLocate, 0, 8, seconds(5))->status == code(PlcStatus::kBusy));
  REQUIRE(plc.wait_done(7, seconds(60)));
  expect(7, PlcStatus::kOk, "pipeline");
  expect(8, PlcStatus::kBusy, "modbus");

  // The camera fails: the first LOCATE finds out on the camera thread, the next is answered
  // CAMERA_ERROR by the Modbus server at once (sticky) without reaching the daemon's threads.
  { std::ofstream(flag) << "lost\n"; }
  REQUIRE(plc.run(kLocate, 0, 9)->status == code(PlcStatus::kCameraError));
  expect(9, PlcStatus::kCameraError, "pipeline");
  const auto sticky = plc.run(kLocate, 0, 10, seconds(5));
  REQUIRE(sticky);
  CHECK(sticky->status == code(PlcStatus::kCameraError));
  expect(10, PlcStatus::kCameraError, "modbus");
  // The same id written again runs nothing and records nothing.
  REQUIRE(plc.send(kLocate, 0, 10));

  const std::string journal = dir.file("journal.jsonl");
  INFO(daemon.log());
  REQUIRE(wait_for([&] { return journal_lines(journal).size() >= expected.size(); }));
  std::this_thread::sleep_for(milliseconds(300));  // nothing more may arrive
  const auto lines = journal_lines(journal);
  REQUIRE(lines.size() == expected.size());
  std::map<int, int> seen;
  for (const auto& line : lines) {
    const int id = line["request_id"].get<int>();
    ++seen[id];
    REQUIRE(expected.count(id) == 1);
    CHECK(line["status"] == expected[id].first);
    CHECK(line["answered_by"] == expected[id].second);
  }
  for (const auto& [id, n] : seen) CHECK(n == 1);
  // The SELECT line says which label the PLC got; the CAMERA_ERROR lines say why.
  for (const auto& line : lines) {
    if (line["request_id"] == 2) {
      CHECK(line["command"] == "SELECT");
      CHECK(line["result_index"] == 1);
      CHECK(line["label_count"] == 3);
      CHECK(line["labels"].size() == 1);
    }
    if (line["request_id"] == 4) CHECK(line["command"] == "COMMAND_9");
    if (line["request_id"] == 10)
      CHECK_THAT(line["message"].get<std::string>(), Catch::StartsWith("camera not available: "));
  }
  // One spdlog line per request.
  for (const auto& [id, _] : expected)
    CHECK(daemon.count_log("request " + std::to_string(id) + ": ") == 1);

  daemon.send_signal(SIGTERM);
  CHECK(daemon.wait_exit(seconds(60)) == 0);
  CHECK(journal_lines(journal).size() == expected.size());
}

TEST_CASE("SIGHUP with a changed modbus section rebinds and keeps the published result",
          "[integration][threads]") {
  TempDir dir;
  const auto truth = write_scene(dir.path(), three_labels());
  const std::string config = write_config(dir.path(), "d.yaml");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  const int old_port = daemon.port();
  PlcClient plc(old_port);
  const auto located = plc.run(kLocate, 0, 1);
  REQUIRE(located);
  REQUIRE(located->status == code(PlcStatus::kOk));

  // A new port: the old one stops answering, the new one serves the same register image.
  const int new_port = free_tcp_port();
  REQUIRE(new_port > 0);
  edit_file(config, "  port: 0\n", "  port: " + std::to_string(new_port) + "\n");
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(30)));
  INFO(daemon.log());
  REQUIRE(daemon.wait_log("reload: " + config + " applied", seconds(10)));
  CHECK(daemon.port() == new_port);
  CHECK(plc.read(100, 1).empty());  // its connection was to the old address: closed
  PlcClient old_again(old_port);
  CHECK((!old_again.connected() || old_again.read(100, 1).empty()));
  PlcClient moved(new_port);
  REQUIRE(moved.connected());
  const PlcView kept = moved.view();
  CHECK(kept.done_id == 1);
  CHECK(kept.status == code(PlcStatus::kOk));
  CHECK(kept.label_count == located->label_count);
  CHECK(cv::norm(kept.centroid_mm - located->centroid_mm) < 1e-3);

  // word_order little: the same result, re-encoded in place.
  edit_file(config, "  port: " + std::to_string(new_port) + "\n",
            "  port: " + std::to_string(new_port) + "\n  word_order: little\n");
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(30)));
  REQUIRE(daemon.count_log("reload: " + config + " applied") == 2);
  const PlcView little = moved.view(WordOrder::kLittle);
  CHECK(little.done_id == 1);
  CHECK(little.frame_seq == located->frame_seq);
  CHECK(cv::norm(little.centroid_mm - located->centroid_mm) < 1e-3);
  CHECK(cv::norm(little.euler - located->euler) < 1e-3);
  const auto next = moved.run(kLocate, 0, 2, seconds(60), WordOrder::kLittle);
  REQUIRE(next);
  CHECK(next->status == code(PlcStatus::kOk));
  CHECK(nearest_truth(truth, next->centroid_mm).second < 5.0);

  // An allowlist without us: the open connection is closed, a new one refused.
  edit_file(config, "  word_order: little\n", "  word_order: little\n  allow: [10.9.8.7]\n");
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(30)));
  REQUIRE(daemon.count_log("reload: " + config + " applied") == 3);
  CHECK(moved.read(100, 1).empty());
  PlcClient refused(new_port);
  CHECK(refused.read(100, 1).empty());
}

TEST_CASE("SIGHUP with a modbus section that cannot apply changes nothing",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  const std::string config = write_config(dir.path(), "d.yaml");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  PlcClient plc(daemon.port());
  REQUIRE(plc.run(kLocate, 0, 1)->status == code(PlcStatus::kOk));

  // A value out of range: the file:line:column:key message, the old server keeps serving.
  edit_file(config, "  port: 0\n", "  port: 70000\n");
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(30)));
  INFO(daemon.log());
  REQUIRE(daemon.wait_log("reload rejected", seconds(10)));
  CHECK(daemon.log().find(config + ":8:9: modbus.port: expected an integer in [0, 65535]") !=
        std::string::npos);
  CHECK(plc.run(kLocate, 0, 2)->status == code(PlcStatus::kOk));

  // A port that is taken (by this test) plus a new recipe: the bind fails at apply time and
  // the whole reload is refused, recipe included.
  const int taken = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  REQUIRE(::bind(taken, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  REQUIRE(::listen(taken, 1) == 0);
  REQUIRE(::getsockname(taken, reinterpret_cast<sockaddr*>(&a), &len) == 0);
  const int taken_port = ntohs(a.sin_port);
  edit_file(config, "  port: 70000\n", "  port: " + std::to_string(taken_port) + "\n");
  { std::ofstream(config, std::ios::app) << "recipes:\n  - {number: 5, name: small}\n"; }
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(30)));
  REQUIRE(daemon.count_log("reload rejected") == 2);
  CHECK(daemon.log().find("cannot listen on 127.0.0.1:" + std::to_string(taken_port)) !=
        std::string::npos);
  CHECK(plc.run(kRecipe, 5, 3, seconds(5))->status == code(PlcStatus::kBadIndex));
  CHECK(plc.run(kLocate, 0, 4)->status == code(PlcStatus::kOk));
  ::close(taken);
}

TEST_CASE("SIGHUP with a changed cameras section serves the new scenes", "[integration][threads]") {
  TempDir dir;
  TempDir other;
  write_scene(dir.path(), three_labels());
  auto two = three_labels();
  two.pop_back();
  write_scene(other.path(), two);  // same rig, so the same calibration
  const std::string config = write_config(dir.path(), "d.yaml");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  PlcClient plc(daemon.port());
  const auto before = plc.run(kLocate, 0, 1);
  REQUIRE(before);
  REQUIRE(before->status == code(PlcStatus::kOk));
  CHECK(before->label_count == 3);

  edit_file(config, dir.path() + "/scenes/*/left.png", other.path() + "/scenes/*/left.png");
  edit_file(config, dir.path() + "/scenes/*/right.png", other.path() + "/scenes/*/right.png");
  daemon.send_signal(SIGHUP);
  INFO(daemon.log());
  REQUIRE(daemon.wait_log("cameras: re-opened", seconds(30)));
  const auto after = plc.run(kLocate, 0, 2);
  REQUIRE(after);
  REQUIRE(after->status == code(PlcStatus::kOk));
  CHECK(after->label_count == 2);
  REQUIRE(wait_for([&] { return journal_lines(dir.file("journal.jsonl")).size() == 2; }));
  const auto lines = journal_lines(dir.file("journal.jsonl"));
  CHECK(lines[1]["source"].get<std::string>().find(other.path()) != std::string::npos);

  // A glob that matches nothing: the reload applies (cameras may come later), CAMERA_ERROR.
  edit_file(config, other.path() + "/scenes/*/left.png", other.path() + "/none/*/left.png");
  edit_file(config, other.path() + "/scenes/*/right.png", other.path() + "/none/*/right.png");
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_log("camera lost", seconds(30)));
  CHECK(plc.run(kLocate, 0, 3)->status == code(PlcStatus::kCameraError));
}

TEST_CASE("modbus.listen :: serves IPv4 clients on a dual-stack socket", "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), {});
  const std::string config = write_config(dir.path(), "d.yaml");
  edit_file(config, "  listen: 127.0.0.1\n", "  listen: \"::\"\n");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  INFO(daemon.log());
  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());
  const auto v = plc.run(kLocate, 0, 1);
  REQUIRE(v);
  CHECK(v->status == code(PlcStatus::kNoLabel));
  // And the allowlist judges an IPv4 client of "::" by its IPv4 address.
  edit_file(config, "  listen: \"::\"\n", "  listen: \"::\"\n  allow: [10.0.0.1]\n");
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(30)));
  PlcClient refused(daemon.port());
  CHECK(refused.read(100, 1).empty());
}

TEST_CASE("labelposed --check-config: 0 on a valid file, 1 with file:line:column:key",
          "[integration]") {
  TempDir dir;
  write_scene(dir.path(), {});
  const std::string good = write_config(dir.path(), "good.yaml");
  const std::string bad = write_config(dir.path(), "bad.yaml", "", "  word_ordr: big\n");
  const std::string out = dir.file("out.txt");
  const std::string bin = LABELPOSED_PATH;
  CHECK(std::system((bin + " --check-config " + good + " > " + out + " 2>&1").c_str()) == 0);
  CHECK(read_file(out).find(good + ": ok") != std::string::npos);
  const int rc = std::system((bin + " --check-config " + bad + " > " + out + " 2>&1").c_str());
  CHECK(WEXITSTATUS(rc) == 1);
  CHECK(read_file(out).find(bad + ":9:3: modbus.word_ordr: unknown key") != std::string::npos);
}
