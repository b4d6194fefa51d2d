// SPDX-License-Identifier: Apache-2.0
// labelposed end to end: files driver on rendered scenes of known truth, a PLC over 127.0.0.1.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "pipeline/rigid_transform.hpp"
#include "tests/integration/daemon_harness.hpp"

using namespace labelpose::itest;
using labelpose::protocol::PlcStatus;
using labelpose::protocol::WordOrder;
using std::chrono::milliseconds;
using std::chrono::seconds;

namespace {

// The published pose must be one of the truth labels (centroid, normal, long axis).
void check_against_truth(const PlcView& v, const std::vector<labelpose::testing::TruthLabel>& t) {
  const auto [index, distance_mm] = nearest_truth(t, v.centroid_mm);
  INFO("published centroid " << v.centroid_mm << ", nearest truth " << index << " at "
                             << distance_mm << " mm");
  REQUIRE(index >= 0);
  CHECK(distance_mm < 5.0);
  const auto& truth = t[static_cast<std::size_t>(index)].pose;
  CHECK(angle_deg(v.z_axis, truth.z_axis) < 3.0);
  // The long axis has a sign ambiguity (a rectangle looks the same turned by 180 degrees).
  CHECK(std::min(angle_deg(v.x_axis, truth.x_axis), angle_deg(v.x_axis, -truth.x_axis)) < 3.0);
  CHECK(v.long_mm == Approx(truth.long_side_mm).margin(3.0));
  CHECK(v.short_mm == Approx(truth.short_side_mm).margin(3.0));
}

std::ptrdiff_t count_files(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return 0;
  return std::distance(std::filesystem::directory_iterator(dir),
                       std::filesystem::directory_iterator{});
}

}  // namespace

TEST_CASE("LOCATE publishes the truth's pose, SELECT pages, a bad index is refused, journal",
          "[integration][threads]") {
  TempDir dir;
  const auto truth = write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));
  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());

  const auto v = plc.run(kLocate, 0, 7);
  REQUIRE(v);
  INFO(daemon.log());
  CHECK(v->ack_id == 7);
  REQUIRE(v->status == code(PlcStatus::kOk));
  CHECK(v->label_count == truth.size());
  CHECK(v->result_index == 0);
  CHECK(v->captured_id == 7);
  CHECK(v->frame_seq >= 1);
  check_against_truth(*v, truth);

  // Paging: every published result is a different truth label.
  std::set<int> seen{nearest_truth(truth, v->centroid_mm).first};
  for (std::uint16_t k = 1; k < v->label_count; ++k) {
    const auto page = plc.run(kSelect, k, static_cast<std::uint16_t>(7 + k));
    REQUIRE(page);
    CHECK(page->status == code(PlcStatus::kOk));
    CHECK(page->result_index == k);
    check_against_truth(*page, truth);
    seen.insert(nearest_truth(truth, page->centroid_mm).first);
  }
  CHECK(seen.size() == v->label_count);

  const auto bad = plc.run(kSelect, v->label_count, 100);
  REQUIRE(bad);
  CHECK(bad->status == code(PlcStatus::kBadIndex));

  // The journal has every request (the LOCATE, each SELECT, the bad one), flushed as soon as it
  // was answered (the daemon still runs). It is written right after done_id: give it a moment.
  const std::size_t requests = 1 + (v->label_count - 1) + 1;
  REQUIRE(wait_for([&] { return journal_lines(dir.file("journal.jsonl")).size() == requests; }));
  const auto lines = journal_lines(dir.file("journal.jsonl"));
  REQUIRE(lines.size() == requests);
  // Lines are written as answers are in place: the LOCATE's (from the worker) may follow the first
  // SELECT's (from the server), so look them up by request id.
  std::map<int, nlohmann::json> by_id;
  for (const auto& l : lines) by_id[l["request_id"].get<int>()] = l;
  CHECK(by_id.size() == requests);
  REQUIRE(by_id.count(7) == 1);
  CHECK(by_id[7]["command"] == "LOCATE");
  CHECK(by_id[7]["status"] == "OK");
  CHECK(by_id[7]["labels"].size() == truth.size());
  REQUIRE(by_id.count(100) == 1);
  CHECK(by_id[100]["status"] == "BAD_INDEX");
  // Diagnostics: the annotated image of the request.
  CHECK(wait_for([&] { return count_files(dir.file("diag")) == 1; }));

  daemon.send_signal(SIGTERM);
  CHECK(daemon.wait_exit(seconds(60)) == 0);
}

TEST_CASE("an independent client (pymodbus) drives the handshake and reads the same pose",
          "[integration][threads]") {
  TempDir dir;
  const auto truth = write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));
  const std::string out = dir.file("py.json");
  const std::string cmd = std::string("/usr/bin/python3 ") + LABELPOSE_SOURCE_DIR +
                          "/tests/integration/pymodbus_peer.py 127.0.0.1 " +
                          std::to_string(daemon.port()) + " 41 > " + out;
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::ifstream in(out);
  const auto j = nlohmann::json::parse(in);
  INFO(j.dump());
  REQUIRE(j["done_id"] == 41);
  REQUIRE(j["status"] == 0);
  std::vector<std::uint16_t> regs = j["registers"].get<std::vector<std::uint16_t>>();
  const PlcView v = decode_view(regs, WordOrder::kBig);
  check_against_truth(v, truth);

  // mbpoll, a third implementation, reads the same done_id (1-based reference 103).
  const std::string mb = "mbpoll -m tcp -p " + std::to_string(daemon.port()) +
                         " -a 1 -t 4 -r 103 -c 1 -1 127.0.0.1 > " + dir.file("mb.txt");
  REQUIRE(std::system(mb.c_str()) == 0);
  std::ifstream mbin(dir.file("mb.txt"));
  const std::string mbtext((std::istreambuf_iterator<char>(mbin)), {});
  CHECK(mbtext.find("[103]: \t41") != std::string::npos);
}

TEST_CASE("BUSY while a LOCATE runs, BAD_COMMAND, and no old result under a new done_id",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));
  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());

  REQUIRE(plc.send(kLocate, 0, 1));
  // The second LOCATE arrives while the first runs (the pipeline takes far longer than a write).
  const auto busy = plc.run(kLocate, 0, 2, seconds(5));
  REQUIRE(busy);
  CHECK(busy->status == code(PlcStatus::kBusy));
  CHECK(busy->label_count == 0);
  REQUIRE(plc.wait_done(1, seconds(60)));
  CHECK(plc.view().status == code(PlcStatus::kOk));

  const auto bad = plc.run(9, 0, 3);
  REQUIRE(bad);
  CHECK(bad->status == code(PlcStatus::kBadCommand));
  CHECK(bad->label_count == 0);
  CHECK(bad->centroid_mm == cv::Vec3d(0, 0, 0));
}

TEST_CASE("modbus.word_order: little puts the low word first", "[integration][threads]") {
  TempDir dir;
  const auto truth = write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml", "", "  word_order: little\n")));
  PlcClient plc(daemon.port());
  const auto v = plc.run(kLocate, 0, 5, seconds(60), WordOrder::kLittle);
  REQUIRE(v);
  REQUIRE(v->status == code(PlcStatus::kOk));
  check_against_truth(*v, truth);
  // Read as big-endian words, the same registers are not that pose.
  const PlcView wrong = plc.view(WordOrder::kBig);
  CHECK(cv::norm(wrong.centroid_mm - v->centroid_mm) > 1.0);
}

TEST_CASE("allowlist refuses 127.0.0.1 when it is not listed", "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml", "", "  allow: [10.11.12.13]\n")));
  PlcClient plc(daemon.port());
  // The TCP connect may succeed before the server closes it; no request gets an answer.
  CHECK(plc.read(100, 1).empty());
}

TEST_CASE("16 clients at once, and a malformed frame closes only its own connection",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));
  std::vector<std::unique_ptr<PlcClient>> clients;
  for (int i = 0; i < 16; ++i) {
    clients.push_back(std::make_unique<PlcClient>(daemon.port()));
    REQUIRE(clients.back()->connected());
    REQUIRE(clients.back()->read(100, 4).size() == 4);
  }
  // A raw socket that sends an MBAP header with a length of 0: not Modbus.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(daemon.port()));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  const unsigned char junk[] = {0x00, 0x01, 0x12, 0x34, 0x00, 0x00, 0xff, 0xff};
  REQUIRE(::send(fd, junk, sizeof junk, 0) == static_cast<ssize_t>(sizeof junk));
  timeval tv{5, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  char buf[64];
  CHECK(::recv(fd, buf, sizeof buf, 0) == 0);  // closed by the server
  ::close(fd);
  for (auto& c : clients) CHECK(c->read(100, 4).size() == 4);
  // And they can still run the handshake.
  const auto v = clients[3]->run(kLocate, 0, 77);
  REQUIRE(v);
  CHECK(v->status == code(PlcStatus::kOk));
  CHECK(clients[11]->view().done_id == 77);
}

TEST_CASE("SIGHUP: a bad file is rejected and the running config stays, a good one applies",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  const std::string config = write_config(dir.path(), "d.yaml");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  PlcClient plc(daemon.port());
  const auto before = plc.run(kRecipe, 5, 1, seconds(5));
  REQUIRE(before);
  CHECK(before->status == code(PlcStatus::kBadIndex));

  // A typo: rejected with file:line:column:key, the daemon keeps serving the old config.
  {
    std::ofstream(config, std::ios::app)
        << "recipes:\n  - {number: 5, name: small, pipeline: {matchin: {ratio: 0.7}}}\n";
  }
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_log("reload rejected", seconds(30)));
  CHECK(daemon.log().find("pipeline.matchin: unknown key") != std::string::npos);
  const auto still = plc.run(kRecipe, 5, 2, seconds(5));
  REQUIRE(still);
  CHECK(still->status == code(PlcStatus::kBadIndex));
  const auto locate = plc.run(kLocate, 0, 3);
  REQUIRE(locate);
  CHECK(locate->status == code(PlcStatus::kOk));

  // The fixed file adds recipe 5.
  write_config(dir.path(), "d.yaml",
               "recipes:\n  - {number: 5, name: small, pipeline: {matching: {ratio: 0.7}}}\n");
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_log("reload: " + config + " applied", seconds(30)));
  const auto after = plc.run(kRecipe, 5, 4, seconds(5));
  REQUIRE(after);
  CHECK(after->status == code(PlcStatus::kOk));
  CHECK(after->recipe == 5);
  const auto locate5 = plc.run(kLocate, 0, 6);
  REQUIRE(locate5);
  CHECK(locate5->status == code(PlcStatus::kOk));
  // Requests 1..4 and 6: two refused RECIPEs, a LOCATE, the accepted RECIPE, a LOCATE.
  REQUIRE(wait_for([&] { return journal_lines(dir.file("journal.jsonl")).size() == 5; }));
  const auto lines = journal_lines(dir.file("journal.jsonl"));
  CHECK(lines[4]["request_id"] == 6);
  CHECK(lines[4]["recipe"] == 5);
}

TEST_CASE("warm-up: the active recipe's pipeline runs once before READY, after RECIPE and reload",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  const std::string config =
      write_config(dir.path(), "d.yaml", "recipes:\n  - {number: 5, name: small}\n");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  INFO(daemon.log());
  // Before READY=1 (the harness returns once the daemon says ready), on a pair where it finds
  // the pair's one label: every stage ran.
  const std::string log = daemon.log();
  const auto warm0 = log.find("pipeline for recipe 0: warmed up");
  REQUIRE(warm0 != std::string::npos);
  CHECK(warm0 < log.find("info ready"));
  CHECK(log.find("(4 of 4 labels found", warm0) != std::string::npos);
  CHECK(daemon.count_log("warmed up") == 1);

  // Recipe 5 is warmed up once selected, while the daemon is idle, and serves.
  PlcClient plc(daemon.port());
  REQUIRE(plc.run(kRecipe, 5, 1, seconds(5))->status == code(PlcStatus::kOk));
  REQUIRE(daemon.wait_log("pipeline for recipe 5: warmed up", seconds(10)));
  const auto located = plc.run(kLocate, 0, 2);
  REQUIRE(located);
  CHECK(located->status == code(PlcStatus::kOk));
  CHECK(daemon.count_log("pipeline for recipe 5: warmed up") == 1);  // not again for the LOCATE

  // A reload makes new pipelines: the active one is warmed up again.
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_log("reload: " + config + " applied", seconds(30)));
  CHECK(wait_for([&] { return daemon.count_log("pipeline for recipe 5: warmed up") == 2; }));
  CHECK(daemon.count_log("pipeline for recipe 0: warmed up") == 1);
}

TEST_CASE("SIGTERM stops cleanly, also with a LOCATE running", "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));
  PlcClient plc(daemon.port());
  REQUIRE(plc.send(kLocate, 0, 1));
  daemon.send_signal(SIGTERM);
  CHECK(daemon.wait_notify("STOPPING=1", seconds(5)));
  // The LOCATE in flight is finished first: seconds under ASan, more on a loaded machine. The
  // bound (here and in the other exits) only keeps a daemon that never stops from hanging the test.
  CHECK(daemon.wait_exit(seconds(60)) == 0);
  CHECK(daemon.log().find("stopped") != std::string::npos);
}

TEST_CASE("camera loss: CAMERA_ERROR while the files driver fails, OK again when it is back",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  const std::string flag = dir.file("camera-lost");
  DaemonProcess daemon(dir.path());
  REQUIRE(
      daemon.start(write_config(dir.path(), "d.yaml", "", "", "  lost_flag_file: " + flag + "\n")));
  PlcClient plc(daemon.port());
  const auto ok = plc.run(kLocate, 0, 1);
  REQUIRE(ok);
  CHECK(ok->status == code(PlcStatus::kOk));

  { std::ofstream(flag) << "lost\n"; }
  const auto lost = plc.run(kLocate, 0, 2);
  REQUIRE(lost);
  CHECK(lost->status == code(PlcStatus::kCameraError));
  CHECK(lost->label_count == 0);
  // While lost, the daemon keeps serving: reads work and LOCATE answers CAMERA_ERROR.
  const auto again = plc.run(kLocate, 0, 3, seconds(5));
  REQUIRE(again);
  CHECK(again->status == code(PlcStatus::kCameraError));

  std::filesystem::remove(flag);
  REQUIRE(daemon.wait_log("camera back", seconds(30)));
  const auto back = plc.run(kLocate, 0, 4);
  REQUIRE(back);
  CHECK(back->status == code(PlcStatus::kOk));
  // 1 OK, 2 CAMERA_ERROR from the camera thread, 3 CAMERA_ERROR from the server at once, 4 OK.
  REQUIRE(wait_for([&] { return journal_lines(dir.file("journal.jsonl")).size() == 4; }));
  // The recorder writes each line when its answer is in place: request 2's line (the worker's)
  // may come after request 3's (the server's, at once), so look lines up by request id.
  std::map<int, nlohmann::json> by_id;
  for (const auto& l : journal_lines(dir.file("journal.jsonl")))
    by_id[l["request_id"].get<int>()] = l;
  REQUIRE(by_id.size() == 4);
  CHECK(by_id[1]["status"] == "OK");
  CHECK(by_id[2]["status"] == "CAMERA_ERROR");
  CHECK(by_id[2]["answered_by"] == "pipeline");
  CHECK(by_id[3]["status"] == "CAMERA_ERROR");
  CHECK(by_id[3]["answered_by"] == "modbus");
  CHECK(by_id[4]["status"] == "OK");
}

TEST_CASE("the systemd watchdog is fed while the daemon works", "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml"), {{"WATCHDOG_USEC", "1000000"}}));
  CHECK(daemon.wait_notify("WATCHDOG=1", seconds(5)));
  CHECK(daemon.wait_notify("WATCHDOG=1", seconds(5)));
}

TEST_CASE("a config error stops the start with file:line:column and key", "[integration]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  const std::string config = write_config(dir.path(), "d.yaml", "", "  port: 99999\n");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config, {}, false));
  CHECK(daemon.wait_exit(seconds(30)) == 1);
  CHECK(daemon.log().find(config + ":9:9: modbus.port: expected an integer in [0, 65535], got "
                                   "\"99999\"") != std::string::npos);
}

TEST_CASE("the diagnostics directory keeps only the newest images", "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));  // diagnostics.keep: 2
  PlcClient plc(daemon.port());
  for (std::uint16_t id = 1; id <= 4; ++id) {
    const auto v = plc.run(kLocate, 0, id);
    REQUIRE(v);
    REQUIRE(v->status == code(PlcStatus::kOk));
    // The image is written after done_id (and after the journal line): wait until this
    // request's image is there and the oldest beyond `keep` is gone.
    const std::string mine = "_id" + std::to_string(id) + "_OK.png";
    REQUIRE(wait_for([&] {
      bool found = false;
      for (const auto& e : std::filesystem::directory_iterator(dir.file("diag")))
        found = found || e.path().filename().string().find(mine) != std::string::npos;
      return found && count_files(dir.file("diag")) == std::min<int>(id, 2);
    }));
  }
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir.file("diag")))
    names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  REQUIRE(names.size() == 2);
  CHECK(names[0].find("_id3_OK.png") != std::string::npos);
  CHECK(names[1].find("_id4_OK.png") != std::string::npos);
}

TEST_CASE("labelpose trigger (the README's PLC stand-in) gets the truth's pose from the daemon",
          "[integration][threads]") {
  TempDir dir;
  const auto truth = write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));
  const std::string out = dir.file("trigger.json");
  const std::string cmd = std::string(LABELPOSE_CLI_PATH) + " trigger --host 127.0.0.1 --port " +
                          std::to_string(daemon.port()) + " > " + out;
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::ifstream in(out);
  const auto j = nlohmann::json::parse(in);
  INFO(j.dump());
  REQUIRE(j["status"] == "OK");
  PlcView v;
  const auto vec = [&](const char* k) {
    return cv::Vec3d(j[k][0].get<double>(), j[k][1].get<double>(), j[k][2].get<double>());
  };
  v.centroid_mm = vec("centroid_mm");
  v.x_axis = vec("x_axis");
  v.z_axis = vec("z_axis");
  v.long_mm = j["size_mm"][0].get<double>();
  v.short_mm = j["size_mm"][1].get<double>();
  check_against_truth(v, truth);
}

TEST_CASE("back-to-back LOCATEs, each sent as soon as the last done_id shows, are never BUSY",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), {});  // no labels: NO_LABEL, and fast, so the race window is hit often
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));
  PlcClient plc(daemon.port());
  for (std::uint16_t id = 1; id <= 30; ++id) {
    const auto v = plc.run(kLocate, 0, id);
    REQUIRE(v);
    CHECK(v->status == code(PlcStatus::kNoLabel));
  }
}

TEST_CASE("output.frame: robot publishes poses through robot_from_cam", "[integration][threads]") {
  TempDir dir;
  const auto truth = write_scene(dir.path(), three_labels());
  // A robot base 90 degrees about z from the camera, 1 m away.
  labelpose::RigidTransform robot_from_cam;
  robot_from_cam.R = cv::Matx33d(0, -1, 0, 1, 0, 0, 0, 0, 1);
  robot_from_cam.t_mm = cv::Vec3d(1000, -200, 300);
  REQUIRE(labelpose::save_robot_from_cam(robot_from_cam, {}, dir.file("robot_from_cam.yaml")));
  const std::string config = write_config(dir.path(), "d.yaml");
  std::string text;
  {
    std::ifstream in(config);
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  const auto at = text.find("output:\n");
  REQUIRE(at != std::string::npos);
  text.insert(at + 8,
              "  frame: robot\n  robot_from_cam: " + dir.file("robot_from_cam.yaml") + "\n");
  std::ofstream(config) << text;

  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  PlcClient plc(daemon.port());
  const auto v = plc.run(kLocate, 0, 3);
  REQUIRE(v);
  REQUIRE(v->status == code(PlcStatus::kOk));
  // Map the truth into the robot frame and compare there.
  auto truth_in_robot = truth;
  for (auto& t : truth_in_robot) {
    t.pose.centroid_mm = robot_from_cam.apply(t.pose.centroid_mm);
    t.pose.x_axis = robot_from_cam.rotate(t.pose.x_axis);
    t.pose.z_axis = robot_from_cam.rotate(t.pose.z_axis);
  }
  check_against_truth(*v, truth_in_robot);
  // In the camera frame it would be far from every truth label (the transform moves it ~1 m).
  CHECK(nearest_truth(truth, v->centroid_mm).second > 100.0);
}
