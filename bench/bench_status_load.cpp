// SPDX-License-Identifier: Apache-2.0
// bench_status_load: does the status page slow the PLC? LOCATE cycle time p99 of the real
// labelposed with and without 20 HTTP clients polling the page at 5 Hz (issue 8's "Load:").
//
// Starts labelposed (files driver, a rendered scene with three labels, Modbus and HTTP on
// 127.0.0.1 with ephemeral ports) and runs LOCATE back to back as a PLC does (FC16, FC3 of
// 100..157 every 2 ms until done_id). The run is split into blocks that alternate between "quiet"
// and "polled" (20 clients, each GETting /, /api/status, /api/last, /frames/last.jpg in turn at
// 5 Hz), so a drift of the shared machine's load hits both sides alike. Prints median / p99 of
// the cycle_ms register (daemon side) and of trigger -> done_id (PLC side) for both, and the
// relative change of the p99. A benchmark: it prints figures and asserts nothing about them
// (exit 1 only when a LOCATE is lost or the daemon does not start).
//   bench_status_load [--blocks N (6)] [--requests N per block (30)] [--clients N (20)]
//                     [--hz F (5)] [--jpeg 0: /frames/last.jpg left out of the mix]
//                     [--keep-log PATH: the daemon's log, written there at the end]
//                     [--poller-nice N (19): the pollers' nice value]
// The pollers stand in for browsers on other machines, whose CPU the daemon never shares; here
// they run on its two cores, so by default at nice 19 (their kernel-side networking, which both
// ends of loopback share, still counts). --poller-nice 0 puts them level with the daemon.
// Also prints the CPU the daemon used per second of each phase, split into its threads at nice 0
// (camera, pipeline, Modbus, OpenCV's workers) and at nice +10 (HTTP), and the pollers' own CPU,
// and the load average at start and end (the machine is shared: read the figures with it).
#include <dirent.h>
#include <httplib.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench/bench_stats.hpp"
#include "protocol/register_map.hpp"
#include "tests/integration/daemon_harness.hpp"

namespace itest = labelpose::itest;
namespace reg = labelpose::protocol::reg;
using Clock = std::chrono::steady_clock;
using labelpose::bench::percentile;

namespace {

/// One status-page poller: the four paths in turn, `hz` GETs per second, until `stop`.
struct HttpTotals {
  std::mutex mutex;
  std::map<std::string, long> ok_by_path;
  long errors = 0;
  long bytes = 0;
};

void http_poller(int port, int first, int paths, double hz, int nice_value,
                 const std::atomic<bool>& stop, HttpTotals& totals) {
  // Linux: setpriority on a thread id sets that thread's nice value alone.
  (void)setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), nice_value);
  static const char* const kPaths[] = {"/", "/api/status", "/api/last", "/frames/last.jpg"};
  const auto period =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / hz));
  auto next = Clock::now();
  for (int i = first; !stop; ++i) {
    const std::string path = kPaths[i % paths];
    httplib::Client client("127.0.0.1", port);
    client.set_connection_timeout(2, 0);
    client.set_read_timeout(5, 0);
    const auto res = client.Get(path);
    {
      std::lock_guard lock(totals.mutex);
      if (res && res->status == 200) {
        ++totals.ok_by_path[path];
        totals.bytes += static_cast<long>(res->body.size());
      } else {
        ++totals.errors;
      }
    }
    next += period;
    std::this_thread::sleep_until(next);
  }
}

/// CPU seconds (user + system) used so far by the threads of `pid`, split by the threads' nice
/// value: the daemon's HTTP threads run at +10, so this shows what the page costs and where.
std::map<int, double> cpu_by_nice(pid_t pid) {
  std::map<int, double> out;
  const std::string dir = "/proc/" + std::to_string(pid) + "/task";
  DIR* d = opendir(dir.c_str());
  if (d == nullptr) return out;
  const double tick = static_cast<double>(sysconf(_SC_CLK_TCK));
  while (const dirent* e = readdir(d)) {
    if (e->d_name[0] == '.') continue;
    std::ifstream in(dir + "/" + e->d_name + "/stat");
    std::string line;
    std::getline(in, line);
    const auto close = line.rfind(')');  // the command name may hold spaces
    if (close == std::string::npos) continue;
    std::istringstream fields(line.substr(close + 2));
    std::vector<std::string> f{std::istream_iterator<std::string>(fields), {}};
    // After the name: state(0) ... utime(11) stime(12) ... nice(16).
    if (f.size() < 17) continue;
    out[std::stoi(f[16])] += (std::stod(f[11]) + std::stod(f[12])) / tick;
  }
  closedir(d);
  return out;
}

std::string loadavg() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

double self_cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) / 1e6;
}

}  // namespace

int main(int argc, char** argv) {
  int blocks = 6, requests = 30, clients = 20;
  double hz = 5;
  bool jpeg = true;
  int poller_nice = 19;
  std::string keep_log;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) {
      std::fprintf(stderr, "bench_status_load: %s needs a value\n", a.c_str());
      return 2;
    }
    const std::string text = argv[++i];
    const double value = std::atof(text.c_str());
    if (a == "--keep-log")
      keep_log = text;
    else if (a == "--blocks")
      blocks = static_cast<int>(value);
    else if (a == "--requests")
      requests = static_cast<int>(value);
    else if (a == "--clients")
      clients = static_cast<int>(value);
    else if (a == "--hz")
      hz = value;
    else if (a == "--jpeg")
      jpeg = value != 0;
    else if (a == "--poller-nice")
      poller_nice = static_cast<int>(value);
    else {
      std::fprintf(stderr, "bench_status_load: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (blocks < 2 || requests < 1 || clients < 1 || hz <= 0) {
    std::fprintf(stderr, "bench_status_load: --blocks >= 2, --requests/--clients >= 1, --hz > 0\n");
    return 2;
  }

  itest::TempDir dir;
  (void)itest::write_scene(dir.path(), itest::three_labels());
  // write_config adds `http: {port: 0}`; info level for the line that names the HTTP port.
  const std::string config =
      itest::write_config(dir.path(), "status.yaml", "log:\n  level: info\n");
  itest::DaemonProcess daemon(dir.path());
  const std::string needle = "http: status page on http://127.0.0.1:";
  if (!daemon.start(config) || !daemon.wait_log(needle, std::chrono::seconds(30))) {
    std::fprintf(stderr, "bench_status_load: labelposed did not start:\n%s\n",
                 daemon.log().c_str());
    return 1;
  }
  const std::string log = daemon.log();
  const int http_port = std::atoi(log.c_str() + log.find(needle) + needle.size());
  std::printf(
      "bench_status_load: labelposed pid %d, Modbus 127.0.0.1:%d, HTTP 127.0.0.1:%d; "
      "%d blocks of %d LOCATEs, quiet/polled alternating, %d HTTP clients at %.0f Hz (nice %d)\n",
      static_cast<int>(daemon.pid()), daemon.port(), http_port, blocks, requests, clients, hz,
      poller_nice);
  std::fflush(stdout);

  itest::PlcClient plc(daemon.port());
  if (!plc.connected()) return 1;
  std::uint16_t id = 0;
  // One LOCATE: PLC-side ms and the cycle_ms register; nullopt when done_id never comes.
  auto locate = [&]() -> std::optional<std::pair<double, double>> {
    id = static_cast<std::uint16_t>(id == 65535 ? 1 : id + 1);
    const auto t0 = Clock::now();
    if (!plc.send(1, 0, id)) return std::nullopt;
    while (Clock::now() - t0 < std::chrono::seconds(30)) {
      const auto r = plc.read(100, 58);
      if (!r.empty() && r[reg::kDoneId - 100] == id) {
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        return std::pair{ms, double(labelpose::protocol::decode_u32(
                                 &r[reg::kCycleMs - 100], labelpose::protocol::WordOrder::kBig))};
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return std::nullopt;
  };
  for (int i = 0; i < 3; ++i)  // warm-up: pipeline caches, the first JPEG
    if (!locate()) return 1;

  std::vector<double> plc_ms[2], cycle_ms[2];  // [0] quiet, [1] polled
  HttpTotals totals;
  double polled_s = 0;
  double phase_s[2] = {0, 0}, daemon_cpu[2][2] = {{0, 0}, {0, 0}}, bench_cpu[2] = {0, 0};
  const std::string load_start = loadavg();
  int lost = 0;
  for (int b = 0; b < blocks; ++b) {
    const int polled = b % 2;
    std::atomic<bool> stop{false};
    std::vector<std::thread> pollers;
    if (polled) {
      for (int c = 0; c < clients; ++c)
        pollers.emplace_back(http_poller, http_port, c, jpeg ? 4 : 3, hz, poller_nice,
                             std::cref(stop), std::ref(totals));
      std::this_thread::sleep_for(std::chrono::milliseconds(500));  // all of them running
    }
    const auto t0 = Clock::now();
    const auto cpu0 = cpu_by_nice(daemon.pid());
    const double self0 = self_cpu_s();
    for (int i = 0; i < requests; ++i) {
      const auto r = locate();
      if (!r) {
        ++lost;
        continue;
      }
      plc_ms[polled].push_back(r->first);
      cycle_ms[polled].push_back(r->second);
    }
    const double block_s = std::chrono::duration<double>(Clock::now() - t0).count();
    auto cpu1 = cpu_by_nice(daemon.pid());
    for (const auto& [nice, s] : cpu1) {
      const double before = cpu0.count(nice) ? cpu0.at(nice) : 0.0;
      daemon_cpu[polled][nice > 0 ? 1 : 0] += s - before;
    }
    bench_cpu[polled] += self_cpu_s() - self0;
    phase_s[polled] += block_s;
    if (polled) polled_s += block_s;
    stop = true;
    for (auto& t : pollers) t.join();
    std::printf("block %d (%s): cycle_ms p99 so far quiet %.0f, polled %.0f\n", b,
                polled ? "polled" : "quiet", percentile(cycle_ms[0], 0.99),
                percentile(cycle_ms[1], 0.99));
    std::fflush(stdout);
  }
  daemon.send_signal(SIGTERM);
  (void)daemon.wait_exit(std::chrono::seconds(20));
  if (!keep_log.empty()) std::ofstream(keep_log) << daemon.log();

  long http_ok = 0;
  std::string by_path;
  for (const auto& [path, n] : totals.ok_by_path) {
    http_ok += n;
    by_path += " " + path + " " + std::to_string(n);
  }
  std::printf("HTTP: %ld OK (%.1f/s while polled;%s), %ld failed, %.1f MB served\n", http_ok,
              polled_s > 0 ? double(http_ok) / polled_s : 0.0, by_path.c_str(), totals.errors,
              double(totals.bytes) / 1e6);
  const char* names[2] = {"quiet ", "polled"};
  std::printf("load average: %s at start, %s at end\n", load_start.c_str(), loadavg().c_str());
  for (int p = 0; p < 2; ++p) {
    const double t = phase_s[p] > 0 ? phase_s[p] : 1;
    std::printf(
        "%s CPU per second: daemon %.2f at nice 0 + %.2f at nice +10 (HTTP), bench itself %.2f\n",
        names[p], daemon_cpu[p][0] / t, daemon_cpu[p][1] / t, bench_cpu[p] / t);
  }
  for (int p = 0; p < 2; ++p) {
    std::printf(
        "%s (%zu LOCATEs): cycle_ms median %.0f p99 %.0f | trigger -> done_id median %.1f p99 %.1f "
        "ms\n",
        names[p], cycle_ms[p].size(), percentile(cycle_ms[p], 0.5), percentile(cycle_ms[p], 0.99),
        percentile(plc_ms[p], 0.5), percentile(plc_ms[p], 0.99));
  }
  const double q = percentile(cycle_ms[0], 0.99), s = percentile(cycle_ms[1], 0.99);
  const double qp = percentile(plc_ms[0], 0.99), sp = percentile(plc_ms[1], 0.99);
  std::printf(
      "p99 change with %d clients at %.0f Hz: cycle_ms %+.1f %%, trigger -> done_id %+.1f %%\n",
      clients, hz, q > 0 ? 100 * (s - q) / q : 0.0, qp > 0 ? 100 * (sp - qp) / qp : 0.0);
  std::printf("median change: cycle_ms %+.1f %%\n",
              percentile(cycle_ms[0], 0.5) > 0
                  ? 100 * (percentile(cycle_ms[1], 0.5) - percentile(cycle_ms[0], 0.5)) /
                        percentile(cycle_ms[0], 0.5)
                  : 0.0);
  if (lost > 0) std::printf("FAILED: %d LOCATEs without done_id within 30 s\n", lost);
  return lost > 0 ? 1 : 0;
}
