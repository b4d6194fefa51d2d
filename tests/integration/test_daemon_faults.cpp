// SPDX-License-Identifier: Apache-2.0
// labelposed under injected faults: GigE cameras killed, stalled or dropping packets, a full
// diagnostics disk, the journal removed, SIGHUP storms, PLCs that vanish mid-handshake. Each
// case checks the status the PLC gets, that the daemon keeps serving and recovers, and that the
// journal has exactly one line per request.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "pipeline/stereo_calibration.hpp"
#include "tests/integration/daemon_harness.hpp"

extern char** environ;

using namespace labelpose::itest;
using labelpose::protocol::PlcStatus;
using std::chrono::milliseconds;
using std::chrono::seconds;

namespace {

// Every id in `ids` exactly once in the journal, and nothing else.
void check_journal_has_each_once(const std::string& path, const std::map<int, std::string>& ids) {
  REQUIRE(wait_for([&] { return journal_lines(path).size() >= ids.size(); }));
  std::this_thread::sleep_for(milliseconds(300));
  const auto lines = journal_lines(path);
  CHECK(lines.size() == ids.size());
  std::map<int, int> seen;
  for (const auto& l : lines) {
    const int id = l["request_id"].get<int>();
    ++seen[id];
    INFO("request " << id);
    REQUIRE(ids.count(id) == 1);
    if (!ids.at(id).empty()) CHECK(l["status"] == ids.at(id));
  }
  for (const auto& [id, n] : seen) CHECK(n == 1);
}

// ---- GigE fakes -------------------------------------------------------------------------------

/// This test process (and the daemon it forks) in a private network namespace whose loopback
/// carries 127.0.0.2 and 127.0.0.3, one per fake camera (GVCP's port is fixed). Needs root.
void enter_private_network() {
  INFO("unshare(CLONE_NEWNET): " << std::strerror(errno) << " (the GigE fault tests need root)");
  REQUIRE(::unshare(CLONE_NEWNET) == 0);
  REQUIRE(std::system("ip link set lo up && ip addr add 127.0.0.2/8 dev lo && "
                      "ip addr add 127.0.0.3/8 dev lo") == 0);
}

/// arv-fake-gv-camera-0.8 as a child that can be killed, stopped and continued.
class FakeGigeCamera {
 public:
  FakeGigeCamera(std::string address, std::string serial)
      : address_(std::move(address)), serial_(std::move(serial)) {}
  ~FakeGigeCamera() { kill(); }
  FakeGigeCamera(const FakeGigeCamera&) = delete;
  FakeGigeCamera& operator=(const FakeGigeCamera&) = delete;

  /// `drop_per_mille` > 0: `-r N`, N of every 1000 stream packets dropped.
  bool start(int drop_per_mille = 0) {
    kill();
    const std::string drop = std::to_string(drop_per_mille);
    std::vector<const char*> argv = {"arv-fake-gv-camera-0.8", "-i", address_.c_str(), "-s",
                                     serial_.c_str()};
    if (drop_per_mille > 0) {
      argv.push_back("-r");
      argv.push_back(drop.c_str());
    }
    argv.push_back(nullptr);
    return ::posix_spawnp(&pid_, argv[0], nullptr, nullptr, const_cast<char**>(argv.data()),
                          environ) == 0;
  }
  void signal(int signo) const {
    if (pid_ > 0) ::kill(pid_, signo);
  }
  void kill() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    int st = 0;
    ::waitpid(pid_, &st, 0);
    pid_ = -1;
  }

 private:
  std::string address_, serial_;
  pid_t pid_ = -1;
};

/// A daemon config on the aravis driver with both fakes at 320x240 and a calibration of that
/// size (the fakes' test pattern has no labels: a working camera gives NO_LABEL).
std::string write_gige_config(const std::string& dir) {
  auto rig = labelpose::testing::RigGeometry::close();
  rig.width = 320;
  rig.height = 240;
  rig.focal_px = 250;
  REQUIRE(labelpose::save_stereo_calibration(rig.calibration(), dir + "/calib.yaml"));
  const std::string path = dir + "/gige.yaml";
  std::ofstream(path) << "calibration: " << dir << "/calib.yaml\n"
                      << "cameras:\n"
                      << "  driver: aravis\n"
                      << "  left:  {address: 127.0.0.2, region: {width: 320, height: 240}}\n"
                      << "  right: {address: 127.0.0.3, region: {width: 320, height: 240}}\n"
                      << "  trigger: software\n"
                      << "  timeout_ms: 600\n"
                      << "  reconnect_min_ms: 100\n"
                      << "  reconnect_max_ms: 400\n"
                      << "modbus:\n"
                      << "  listen: 127.0.0.1\n"
                      << "  port: 0\n"
                      << "output:\n"
                      << "  journal: " << dir << "/journal.jsonl\n"
                      << "diagnostics:\n"
                      << "  dir: " << dir << "/diag\n"
                      << "  keep: 2\n"
                      << "server:\n"
                      << "  grab_timeout_ms: 1000\n"
                      << "  reconnect_interval_ms: 200\n";
  return path;
}

/// Requires `needle` in the daemon's log within `timeout`. On failure the message carries the
/// log as it is then (an INFO(daemon.log()) above shows the log only as it was at its line).
void require_log(const DaemonProcess& daemon, const std::string& needle, seconds timeout) {
  if (!daemon.wait_log(needle, timeout))
    FAIL("no '" << needle << "' in the daemon's log within " << timeout.count() << " s; the log:\n"
                << daemon.log());
}

/// LOCATEs (ids from `next_id` on) until one is not CAMERA_ERROR, bounded; the statuses seen are
/// added to `journal` (what each id must be journaled as). Returns the last view.
std::optional<PlcView> locate_until_served(PlcClient& plc, std::uint16_t& next_id,
                                           std::map<int, std::string>& journal,
                                           seconds budget = seconds(40)) {
  const auto deadline = std::chrono::steady_clock::now() + budget;
  while (std::chrono::steady_clock::now() < deadline) {
    const std::uint16_t id = next_id++;
    const auto v = plc.run(kLocate, 0, id, seconds(30));
    if (!v) return std::nullopt;
    journal[id] = std::string(labelpose::protocol::status_name(v->status));
    if (v->status != code(PlcStatus::kCameraError)) return v;
    std::this_thread::sleep_for(milliseconds(200));
  }
  return std::nullopt;
}

}  // namespace

TEST_CASE("fault: GigE camera killed and restarted: CAMERA_ERROR, then served again",
          "[integration][threads][gige]") {
  enter_private_network();
  TempDir dir;
  FakeGigeCamera left("127.0.0.2", "FL01"), right("127.0.0.3", "FR01");
  REQUIRE(left.start());
  REQUIRE(right.start());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_gige_config(dir.path())));
  INFO(daemon.log());
  PlcClient plc(daemon.port());
  std::uint16_t id = 1;
  std::map<int, std::string> journal;
  // The fakes take a moment to bind; the daemon serves CAMERA_ERROR until they answer.
  auto served = locate_until_served(plc, id, journal);
  REQUIRE(served);
  CHECK(served->status == code(PlcStatus::kNoLabel));

  left.kill();
  // The next LOCATE fails on the camera thread (lost or timeout), then the error is sticky.
  const std::uint16_t lost_id = id++;
  const auto lost = plc.run(kLocate, 0, lost_id, seconds(30));
  REQUIRE(lost);
  CHECK(lost->status == code(PlcStatus::kCameraError));
  journal[lost_id] = "CAMERA_ERROR";
  const std::uint16_t sticky_id = id++;
  const auto sticky = plc.run(kLocate, 0, sticky_id, seconds(30));
  REQUIRE(sticky);
  CHECK(sticky->status == code(PlcStatus::kCameraError));
  journal[sticky_id] = "CAMERA_ERROR";
  CHECK(plc.read(100, 4).size() == 4);  // still serving

  REQUIRE(left.start());
  require_log(daemon, "camera back", seconds(40));
  served = locate_until_served(plc, id, journal);
  REQUIRE(served);
  CHECK(served->status == code(PlcStatus::kNoLabel));
  check_journal_has_each_once(dir.file("journal.jsonl"), journal);
  daemon.send_signal(SIGTERM);
  CHECK(daemon.wait_exit(seconds(60)) == 0);
}

TEST_CASE("fault: a stalled GigE camera (frame timeout): CAMERA_ERROR, served again after",
          "[integration][threads][gige]") {
  enter_private_network();
  TempDir dir;
  FakeGigeCamera left("127.0.0.2", "TL01"), right("127.0.0.3", "TR01");
  REQUIRE(left.start());
  REQUIRE(right.start());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_gige_config(dir.path())));
  INFO(daemon.log());
  PlcClient plc(daemon.port());
  std::uint16_t id = 1;
  std::map<int, std::string> journal;
  REQUIRE(locate_until_served(plc, id, journal));

  // SIGSTOP: the process is there but sends nothing; no frame arrives within grab_timeout_ms.
  right.signal(SIGSTOP);
  const std::uint16_t stalled = id++;
  const auto v = plc.run(kLocate, 0, stalled, seconds(30));
  REQUIRE(v);
  CHECK(v->status == code(PlcStatus::kCameraError));
  journal[stalled] = "CAMERA_ERROR";
  right.signal(SIGCONT);
  const auto served = locate_until_served(plc, id, journal);
  REQUIRE(served);
  CHECK(served->status == code(PlcStatus::kNoLabel));
  check_journal_has_each_once(dir.file("journal.jsonl"), journal);
  const auto lines = journal_lines(dir.file("journal.jsonl"));
  for (const auto& l : lines)
    if (l["request_id"] == stalled) CHECK(l["answered_by"] == "pipeline");
}

TEST_CASE("fault: a GigE camera delivering only incomplete frames: CAMERA_ERROR, counted",
          "[integration][threads][gige]") {
  enter_private_network();
  TempDir dir;
  FakeGigeCamera left("127.0.0.2", "IL01"), right("127.0.0.3", "IR01");
  REQUIRE(left.start());
  REQUIRE(right.start());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_gige_config(dir.path())));
  INFO(daemon.log());
  PlcClient plc(daemon.port());
  std::uint16_t id = 1;
  std::map<int, std::string> journal;
  REQUIRE(locate_until_served(plc, id, journal));

  // Restarted dropping 700 of every 1000 stream packets: the control channel works, no frame
  // survives (resends included). The daemon reconnects but its probes find only incomplete
  // frames: CAMERA_ERROR, and the log and the journal say why.
  REQUIRE(left.start(700));
  require_log(daemon, "incomplete frames dropped", seconds(40));
  const std::uint16_t rid = id++;
  const auto v = plc.run(kLocate, 0, rid, seconds(30));
  REQUIRE(v);
  CHECK(v->status == code(PlcStatus::kCameraError));
  journal[rid] = "CAMERA_ERROR";
  CHECK(plc.read(100, 4).size() == 4);
  REQUIRE(
      wait_for([&] { return journal_lines(dir.file("journal.jsonl")).size() >= journal.size(); }));
  bool explained = false;
  for (const auto& l : journal_lines(dir.file("journal.jsonl")))
    if (l["request_id"] == rid)
      explained = l["message"].get<std::string>().find("incomplete frames") != std::string::npos;
  CHECK(explained);

  REQUIRE(left.start());
  const auto served = locate_until_served(plc, id, journal);
  REQUIRE(served);
  CHECK(served->status == code(PlcStatus::kNoLabel));
  check_journal_has_each_once(dir.file("journal.jsonl"), journal);
}

// ---- disks and files --------------------------------------------------------------------------

TEST_CASE("fault: a full diagnostics disk: results still published and journaled",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  const std::string diag = dir.file("diag");
  std::filesystem::create_directories(diag);
  // A 64 KiB tmpfs over the diagnostics directory, in a mount namespace of the daemon's own
  // (nothing outside sees it; it goes when the daemon exits). An annotated image is far larger.
  const std::vector<std::string> wrapper = {
      "unshare",
      "-m",
      "--propagation",
      "private",
      "sh",
      "-c",
      "mount -t tmpfs -o size=64k labelpose-full " + diag + " && exec \"$0\" \"$@\""};
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml"), {}, true, wrapper));
  INFO(daemon.log());
  PlcClient plc(daemon.port());
  std::map<int, std::string> journal;
  for (std::uint16_t id = 1; id <= 3; ++id) {
    const auto v = plc.run(kLocate, 0, id);
    REQUIRE(v);
    CHECK(v->status == code(PlcStatus::kOk));
    journal[id] = "OK";
  }
  REQUIRE(daemon.wait_log("diagnostics: ", seconds(10)));
  CHECK(daemon.log().find(diag) != std::string::npos);  // the message names the directory
  check_journal_has_each_once(dir.file("journal.jsonl"), journal);

  // Space again (the tmpfs grown from inside the daemon's namespace): images are written again.
  const std::string grow =
      "nsenter -t " + std::to_string(daemon.pid()) + " -m mount -o remount,size=64m " + diag;
  REQUIRE(std::system(grow.c_str()) == 0);
  REQUIRE(plc.run(kLocate, 0, 4)->status == code(PlcStatus::kOk));
  journal[4] = "OK";
  const std::string count = "nsenter -t " + std::to_string(daemon.pid()) + " -m sh -c 'ls " + diag +
                            " | grep -c _id4_OK.png' > " + dir.file("n.txt");
  CHECK(wait_for([&] {
    std::system(count.c_str());
    std::ifstream in(dir.file("n.txt"));
    int n = 0;
    in >> n;
    return n == 1;
  }));
  check_journal_has_each_once(dir.file("journal.jsonl"), journal);
  daemon.send_signal(SIGTERM);
  CHECK(daemon.wait_exit(seconds(60)) == 0);
}

TEST_CASE("fault: a journal that cannot be written is reported, the PLC is still served",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), {});
  const std::string config = write_config(dir.path(), "d.yaml");
  {
    std::string text;
    std::ifstream in(config);
    text.assign(std::istreambuf_iterator<char>(in), {});
    const std::string from = "journal: " + dir.file("journal.jsonl");
    text.replace(text.find(from), from.size(), "journal: /dev/full");  // ENOSPC on every write
    std::ofstream(config) << text;
  }
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  PlcClient plc(daemon.port());
  for (std::uint16_t id = 1; id <= 3; ++id)
    CHECK(plc.run(kLocate, 0, id)->status == code(PlcStatus::kNoLabel));
  // The log line of a request is written after its done_id: wait for the last one.
  REQUIRE(daemon.wait_log("request 3: ", seconds(10)));
  INFO(daemon.log());
  REQUIRE(daemon.wait_log("not journaled", seconds(10)));
  CHECK(daemon.log().find("/dev/full") != std::string::npos);
  // Reported once while it stays broken, not once per request.
  CHECK(daemon.count_log("not journaled") == 1);
  for (std::uint16_t id = 1; id <= 3; ++id)
    CHECK(daemon.count_log("request " + std::to_string(id) + ": ") == 1);
}

TEST_CASE("fault: a file size limit (EFBIG, SIGXFSZ) fails writes, never the daemon",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  // 16 blocks of 512 bytes (dash's unit): no annotated image fits, a few journal lines do.
  const std::vector<std::string> wrapper = {"sh", "-c", "ulimit -f 16 && exec \"$0\" \"$@\""};
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml"), {}, true, wrapper));
  PlcClient plc(daemon.port());
  std::uint16_t id = 1;
  for (; id <= 20 && daemon.count_log("not journaled") == 0; ++id) {
    const auto v = plc.run(kLocate, 0, id);
    REQUIRE(v);
    CHECK(v->status == code(PlcStatus::kOk));
    REQUIRE(daemon.wait_log("request " + std::to_string(id) + ": ", seconds(10)));
  }
  INFO(daemon.log());
  CHECK(daemon.count_log("not journaled") == 1);
  CHECK(daemon.log().find("File too large") != std::string::npos);
  CHECK(daemon.log().find("diagnostics: cannot write") != std::string::npos);
  // Every line that was written is whole (a line cut by the limit is taken back), and the
  // daemon still serves and stops cleanly.
  const auto lines = journal_lines(dir.file("journal.jsonl"));
  CHECK(lines.size() >= 1);
  std::ifstream raw(dir.file("journal.jsonl"));
  const std::string text((std::istreambuf_iterator<char>(raw)), {});
  CHECK(static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')) == lines.size());
  CHECK((text.empty() || text.back() == '\n'));
  CHECK(plc.run(kLocate, 0, id)->status == code(PlcStatus::kOk));
  daemon.send_signal(SIGTERM);
  CHECK(daemon.wait_exit(seconds(60)) == 0);
}

TEST_CASE("fault: the journal removed or rotated while running: a new file, nothing after lost",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), {});
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));
  PlcClient plc(daemon.port());
  const std::string journal = dir.file("journal.jsonl");
  REQUIRE(plc.run(kLocate, 0, 1)->status == code(PlcStatus::kNoLabel));
  REQUIRE(wait_for([&] { return journal_lines(journal).size() == 1; }));

  std::filesystem::remove(journal);
  REQUIRE(plc.run(kLocate, 0, 2)->status == code(PlcStatus::kNoLabel));
  REQUIRE(plc.run(7, 0, 3)->status == code(PlcStatus::kBadCommand));
  INFO(daemon.log());
  check_journal_has_each_once(journal, {{2, "NO_LABEL"}, {3, "BAD_COMMAND"}});
  CHECK(daemon.wait_log("was removed or replaced", seconds(5)));

  // logrotate's way: renamed away; the old file keeps what it had, the new one what follows.
  std::filesystem::rename(journal, journal + ".1");
  REQUIRE(plc.run(kLocate, 0, 4)->status == code(PlcStatus::kNoLabel));
  check_journal_has_each_once(journal, {{4, "NO_LABEL"}});
  check_journal_has_each_once(journal + ".1", {{2, "NO_LABEL"}, {3, "BAD_COMMAND"}});
}

// ---- signals and clients ----------------------------------------------------------------------

TEST_CASE("fault: a SIGHUP storm while the PLC runs LOCATE/SELECT back to back",
          "[integration][threads]") {
  TempDir dir;
  const auto truth = write_scene(dir.path(), three_labels());
  const std::string config = write_config(dir.path(), "d.yaml");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  PlcClient plc(daemon.port());
  std::atomic<bool> done{false};
  std::atomic<int> sent{0};
  // 200 SIGHUPs at 5 ms, alternating a good file with a new recipe, the same file, and a bad one.
  std::thread storm([&] {
    for (int i = 0; i < 200 && !done; ++i) {
      if (i % 50 == 10)
        write_config(dir.path(), "d.yaml", "recipes:\n  - {number: 2, name: two}\n");
      if (i % 50 == 30) write_config(dir.path(), "d.yaml", "bogus_section: 1\n");
      if (i % 50 == 40) write_config(dir.path(), "d.yaml");
      daemon.send_signal(SIGHUP);
      ++sent;
      // Paces the storm and reads the notify socket as systemd would: a full socket would
      // block the daemon's sd_notify (the harness only reads it when asked).
      (void)daemon.wait_notify("\n-never-", milliseconds(5));
    }
  });
  std::map<int, std::string> journal;
  std::uint16_t id = 1;
  for (int k = 0; k < 8; ++k) {
    const std::uint16_t locate_id = id++;
    const auto v = plc.run(kLocate, 0, locate_id);
    REQUIRE(v);
    CHECK(v->status == code(PlcStatus::kOk));
    journal[locate_id] = "OK";
    if (v->status == code(PlcStatus::kOk)) CHECK(nearest_truth(truth, v->centroid_mm).second < 5.0);
    const std::uint16_t select_id = id++;
    const auto page = plc.run(kSelect, 1, select_id, seconds(10));
    REQUIRE(page);
    CHECK(page->status == code(PlcStatus::kOk));
    journal[select_id] = "OK";
  }
  done = true;
  storm.join();
  INFO(daemon.log() << "\n" << sent << " SIGHUPs sent");
  CHECK(sent > 0);
  CHECK(daemon.count_log("reload") > 0);
  // Still alive and serving after the storm, with the last file (the good one) applied.
  write_config(dir.path(), "d.yaml");
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(60)));
  const std::uint16_t last = id++;
  REQUIRE(plc.run(kLocate, 0, last)->status == code(PlcStatus::kOk));
  journal[last] = "OK";
  check_journal_has_each_once(dir.file("journal.jsonl"), journal);
  daemon.send_signal(SIGTERM);
  CHECK(daemon.wait_exit(seconds(60)) == 0);
}

TEST_CASE("fault: a PLC that disconnects mid-handshake, another client sees the result",
          "[integration][threads]") {
  TempDir dir;
  const auto truth = write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(write_config(dir.path(), "d.yaml")));
  const int port = daemon.port();

  // 1. LOCATE written, connection dropped before the ack is read.
  {
    PlcClient gone(port);
    REQUIRE(gone.send(kLocate, 0, 11));
  }
  PlcClient plc(port);
  REQUIRE(plc.wait_done(11, seconds(60)));
  const PlcView v = plc.view();
  CHECK(v.status == code(PlcStatus::kOk));
  CHECK(nearest_truth(truth, v.centroid_mm).second < 5.0);

  // 2. Half a write request (header and part of the PDU), then the socket closes.
  for (std::size_t cut : {3u, 7u, 10u}) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    // FC16 to 0..2 = {LOCATE, 0, 12}, cut short.
    const unsigned char frame[] = {0x00, 0x05, 0x00, 0x00, 0x00, 0x0d, 0x01, 0x10, 0x00, 0x00,
                                   0x00, 0x03, 0x06, 0x00, 0x01, 0x00, 0x00, 0x00, 0x0c};
    REQUIRE(::send(fd, frame, cut, 0) == static_cast<ssize_t>(cut));
    ::close(fd);
  }
  // Nothing ran: id 12 never arrived whole.
  CHECK(plc.view().done_id == 11);

  // 3. The same PLC reconnects and writes the same id again: nothing runs twice.
  {
    PlcClient again(port);
    REQUIRE(again.send(kLocate, 0, 11));
    REQUIRE(again.run(kSelect, 2, 13, seconds(10))->status == code(PlcStatus::kOk));
  }
  INFO(daemon.log());
  check_journal_has_each_once(dir.file("journal.jsonl"), {{11, "OK"}, {13, "OK"}});
  daemon.send_signal(SIGTERM);
  CHECK(daemon.wait_exit(seconds(60)) == 0);
}
