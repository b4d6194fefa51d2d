// SPDX-License-Identifier: Apache-2.0
// bench_daemon: trigger-to-done_id latency of labelposed over loopback Modbus, and its RSS after.
//
// Starts the real daemon (files driver) on a rendered scene, runs N LOCATE handshakes with
// libmodbus as a PLC does (FC16 to 0..2, poll done_id every `--poll-ms`, FC3 of the block) and
// prints median / p90 / p99 / max of trigger → done_id (PLC side) and of the daemon's own
// cycle_ms register, then VmRSS / VmHWM of the daemon. Prints figures; asserts nothing.
//   bench_daemon [--requests N] [--scene labels|empty|bin] [--poll-ms MS]
// `labels`: three labels at 1.3–1.6 m (the pipeline's time dominates). `empty`: a scene without
// labels (NO_LABEL), which leaves the daemon's and the protocol's own overhead. `bin`: eight
// bench_pipeline scenes at the paper geometry (about 14 labels each), one after the other as a
// cell's frames differ from pick to pick.
#include <modbus.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <thread>
#include <vector>

#include "bench/bench_stats.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "protocol/register_map.hpp"
#include "tests/support/scene_renderer.hpp"

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using labelpose::bench::percentile;

namespace {

std::string proc_status(pid_t pid, const char* key) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind(key, 0) == 0) {
      // "VmRSS:\t   53664 kB" -> "53664"
      const auto first = line.find_first_of("0123456789");
      const auto last = line.find_last_of("0123456789");
      if (first != std::string::npos) return line.substr(first, last - first + 1);
    }
  return "?";
}

}  // namespace

int main(int argc, char** argv) {
  int requests = 1000;
  int poll_ms = 1;
  std::string scene_kind = "labels";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--requests")
      requests = std::atoi(argv[i + 1]);
    else if (a == "--scene")
      scene_kind = argv[i + 1];
    else if (a == "--poll-ms")
      poll_ms = std::atoi(argv[i + 1]);
  }

  if (scene_kind != "labels" && scene_kind != "empty" && scene_kind != "bin") {
    std::fprintf(stderr, "bench_daemon: --scene '%s' is not labels, empty or bin\n",
                 scene_kind.c_str());
    return 2;
  }
  char templ[] = "/tmp/labelpose-bench-daemon-XXXXXX";
  const std::string dir = mkdtemp(templ);
  const auto rig = labelpose::testing::RigGeometry::paper();
  std::vector<labelpose::testing::LabelSpec> specs;
  if (scene_kind == "labels") {
    specs = {{{-220, -80, 1400}, {0.10, 0.05, -1}, 15, 110, 70, -1},
             {{30, 60, 1500}, {-0.05, 0.12, -1}, -30, 130, 80, -1},
             {{260, -40, 1450}, {0.0, -0.08, -1}, 60, 95, 65, -1}};
  }
  std::vector<labelpose::testing::Scene> scenes;
  if (scene_kind == "bin") {
    for (std::uint64_t k = 0; k < 8; ++k)
      scenes.push_back(labelpose::testing::render_scene(rig, {}, 1000 + k));
  } else {
    scenes.push_back(labelpose::testing::render_scene(rig, {}, specs, 7));
  }
  std::size_t labels = 0;
  for (std::size_t k = 0; k < scenes.size(); ++k) {
    const std::string sub = "/s/00" + std::to_string(k);  // k < 10: sorted as rendered
    fs::create_directories(dir + sub);
    cv::imwrite(dir + sub + "/left.png", scenes[k].left);
    cv::imwrite(dir + sub + "/right.png", scenes[k].right);
    labels += scenes[k].labels.size();
  }
  (void)labelpose::save_stereo_calibration(scenes[0].calib, dir + "/calib.yaml");
  const std::string config = dir + "/bench.yaml";
  std::ofstream(config) << "calibration: " << dir << "/calib.yaml\n"
                        << "cameras: {driver: files, left: {glob: \"" << dir
                        << "/s/*/left.png\"}, right: {glob: \"" << dir << "/s/*/right.png\"}}\n"
                        << "modbus: {listen: 127.0.0.1, port: 0}\n"
                        << "output: {journal: " << dir << "/journal.jsonl}\n"
                        << "log: {level: warn}\n";

  // systemd's side of sd_notify, to learn the port from READY=1.
  const std::string sock_path = dir + "/notify.sock";
  const int sock = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", sock_path.c_str());
  if (::bind(sock, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) return 1;
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    ::setenv("NOTIFY_SOCKET", sock_path.c_str(), 1);
    const char* args[] = {"labelposed", "--config", config.c_str(), nullptr};
    ::execv(LABELPOSED_PATH, const_cast<char* const*>(args));
    std::_Exit(127);
  }
  int port = 0;
  char buf[2048];
  const auto start_deadline = Clock::now() + std::chrono::seconds(120);
  while (port == 0 && Clock::now() < start_deadline) {
    pollfd p{sock, POLLIN, 0};
    if (::poll(&p, 1, 200) <= 0) continue;
    const ssize_t n = ::recv(sock, buf, sizeof buf - 1, 0);
    if (n <= 0) continue;
    const std::string msg(buf, static_cast<std::size_t>(n));
    if (const auto at = msg.find("serving Modbus on ");
        msg.find("READY=1") != std::string::npos && at != std::string::npos)
      port = std::atoi(msg.c_str() + msg.find(':', at + 18) + 1);
  }
  if (port == 0) {
    std::fprintf(stderr, "bench_daemon: labelposed did not become ready\n");
    ::kill(pid, SIGKILL);
    return 1;
  }
  std::printf(
      "bench_daemon: labelposed pid %d on 127.0.0.1:%d, scene '%s' (%zu pair%s, %zu labels), %d "
      "requests, poll every %d ms\n",
      static_cast<int>(pid), port, scene_kind.c_str(), scenes.size(), scenes.size() == 1 ? "" : "s",
      labels, requests, poll_ms);
  std::printf("RSS after start: %s kB\n", proc_status(pid, "VmRSS").c_str());

  modbus_t* ctx = modbus_new_tcp("127.0.0.1", port);
  modbus_set_response_timeout(ctx, 5, 0);
  if (modbus_connect(ctx) != 0) return 1;
  std::vector<double> latency_ms, cycle_ms;
  int by_status[8] = {};  // register 103 values 0..6, 7 = anything else
  for (int i = 0; i < requests; ++i) {
    const auto id = static_cast<std::uint16_t>(i % 65535 + 1);
    const std::uint16_t words[3] = {1, 0, id};
    const auto t0 = Clock::now();
    if (modbus_write_registers(ctx, 0, 3, words) != 3) break;
    std::uint16_t done = 0;
    while (done != id) {
      if (modbus_read_registers(ctx, labelpose::protocol::reg::kDoneId, 1, &done) != 1) break;
      if (done != id && poll_ms > 0)
        std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms));
    }
    const auto t1 = Clock::now();
    std::uint16_t block[10];
    modbus_read_registers(ctx, 100, 10, block);
    latency_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    cycle_ms.push_back(
        labelpose::protocol::decode_u32(&block[8], labelpose::protocol::WordOrder::kBig));
    ++by_status[std::min<int>(block[3], 7)];
  }
  modbus_close(ctx);
  modbus_free(ctx);

  std::printf("requests done: %zu (OK %d, BUSY %d, NO_LABEL %d, CAMERA_ERROR %d, other %d)\n",
              latency_ms.size(), by_status[0], by_status[1], by_status[2], by_status[3],
              by_status[4] + by_status[5] + by_status[6] + by_status[7]);
  std::printf("trigger -> done_id (PLC side, ms): median %.2f  p90 %.2f  p99 %.2f  max %.2f\n",
              percentile(latency_ms, 0.5), percentile(latency_ms, 0.9),
              percentile(latency_ms, 0.99), percentile(latency_ms, 1.0));
  // The first request after the start: what a cell waits for after every restart.
  if (!latency_ms.empty()) std::printf("first request (PLC side, ms): %.2f\n", latency_ms.front());
  std::printf("cycle_ms register (daemon side, ms): median %.0f  p99 %.0f\n",
              percentile(cycle_ms, 0.5), percentile(cycle_ms, 0.99));
  std::printf("RSS after %zu requests: %s kB (peak %s kB)\n", latency_ms.size(),
              proc_status(pid, "VmRSS").c_str(), proc_status(pid, "VmHWM").c_str());

  ::kill(pid, SIGTERM);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ::close(sock);
  std::error_code ec;
  fs::remove_all(dir, ec);
  return 0;
}
