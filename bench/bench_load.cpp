// SPDX-License-Identifier: Apache-2.0
// bench_load: issue 7's load test. 64 Modbus status pollers at 10 Hz and one PLC running
// LOCATE/SELECT back to back against the real labelposed, with pairing and loss checks.
//
// The daemon (files driver, 127.0.0.1, ephemeral port) replays four rendered scenes with 3, 0, 2
// and 1 labels; the files driver numbers every pair it grabs, so a result's frame_seq names the
// scene it must describe: scene (frame_seq - 1) % 4. The first time the PLC sees a scene it
// checks every label against the scene's truth and keeps the block as that scene's reference;
// from then on every PLC result and every status poller's read must agree with it.
//
// Checks (a failure makes the exit code 1; these are correctness checks, no timing is asserted):
//  - lost: a request whose done_id never came (30 s), or whose ack_id differs in that same read
//  - pairing: a LOCATE whose frame_seq is not newer than the previous one (a stale pair), a
//    label_count or block that is not its scene's, a SELECT k that is not label k of its LOCATE
//    (frame_seq, cycle_ms, label_count, result_index, centroid), SELECT label_count not
//    BAD_INDEX with a zero block; a poller's read whose status/label_count/result_index/block
//    disagree with each other or with the scene of its frame_seq, or a done_id going backwards
//  - any status other than OK / NO_LABEL / BAD_INDEX where the PLC expects one of them; BUSY,
//    which a PLC that waits for done_id should never see, is counted and retried
//  - any failed poller read; RSS growth after warm-up above --max-rss-growth (5 %): the peak of
//    the second half of the run after warm-up against the peak of the first half, VmRSS read
//    every second. One sample is no measure: RSS swings by about 10 MB within a LOCATE (the
//    pipeline's working memory, taken and given back), so a sample between two requests and
//    one inside a request differ by 7 % with nothing leaked. A leak raises the later peak.
// Prints latency median/p99 (PLC side trigger -> done_id, and the cycle_ms register), VmRSS
// every 10 s, and the `reliability-row:` line bench/reliability_report.sh collects.
//   bench_load [--seconds N (600)] [--pollers N (64)] [--poll-hz F (10)] [--max-rss-growth PCT]
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "bench/bench_stats.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "protocol/register_map.hpp"
#include "tests/integration/daemon_harness.hpp"
#include "tests/support/scene_renderer.hpp"

namespace fs = std::filesystem;
namespace itest = labelpose::itest;
namespace reg = labelpose::protocol::reg;
using labelpose::protocol::PlcStatus;
using Clock = std::chrono::steady_clock;
using labelpose::bench::percentile;

namespace {

constexpr double kSameMm = 0.5;    // a result re-computed on the same image: identical
constexpr double kTruthMm = 20.0;  // a label's centroid against the renderer's truth

long vm_rss_kb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::atol(line.c_str() + 6);
  return -1;
}

/// Four scenes with 3, 0, 2 and 1 labels, each at other positions (close rig, 0.7-1.0 m).
std::vector<std::vector<labelpose::testing::LabelSpec>> scene_specs() {
  const auto three = itest::three_labels();
  auto shifted = [](labelpose::testing::LabelSpec s, double dx, double dy) {
    s.centroid_mm[0] += dx;
    s.centroid_mm[1] += dy;
    return s;
  };
  return {three,
          {},
          {shifted(three[0], 40, 20), shifted(three[2], -30, 40)},
          {shifted(three[1], 30, -40)}};
}

/// What a scene's LOCATE gives: one centroid per label, in SELECT order.
struct Reference {
  std::uint16_t label_count = 0;
  std::vector<cv::Vec3d> centroids;
};

/// Shared between the PLC and the pollers: the scene references and the failure log.
class Ledger {
 public:
  explicit Ledger(std::size_t scenes) : refs_(scenes) {}
  std::optional<Reference> reference(std::size_t scene) {
    std::lock_guard lock(mutex_);
    return refs_[scene];
  }
  void set_reference(std::size_t scene, Reference r) {
    std::lock_guard lock(mutex_);
    refs_[scene] = std::move(r);
  }
  void fail(const std::string& kind, const std::string& what) {
    std::lock_guard lock(mutex_);
    if (++failures_[kind] <= 5)
      std::fprintf(stderr, "bench_load: %s: %s\n", kind.c_str(), what.c_str());
  }
  std::map<std::string, long> failures() {
    std::lock_guard lock(mutex_);
    return failures_;
  }

 private:
  std::mutex mutex_;
  std::vector<std::optional<Reference>> refs_;
  std::map<std::string, long> failures_;
};

bool block_is_zero(const std::vector<std::uint16_t>& r) {
  for (int a = reg::kResultBlock; a < reg::kCapturedId; ++a)
    if (r[static_cast<std::size_t>(a - 100)] != 0) return false;
  for (int a = reg::kQuaternion; a < reg::kResultBlockEnd; ++a)
    if (r[static_cast<std::size_t>(a - 100)] != 0) return false;
  return true;
}

std::string describe(const itest::PlcView& v) {
  char b[200];
  std::snprintf(b, sizeof b,
                "done_id %u status %u labels %u index %u frame_seq %u (%.1f %.1f %.1f)", v.done_id,
                v.status, v.label_count, v.result_index, v.frame_seq, v.centroid_mm[0],
                v.centroid_mm[1], v.centroid_mm[2]);
  return b;
}

/// Checks one read of 100..157 against itself and the scene of its frame_seq. Empty = fine.
/// `compared` is set when the read was held against a scene's reference.
std::string check_snapshot(const std::vector<std::uint16_t>& r, Ledger& ledger, std::size_t scenes,
                           bool& compared) {
  const auto v = itest::decode_view(r, labelpose::protocol::WordOrder::kBig);
  if (v.done_id == 0) return "";  // nothing done yet
  const auto status = static_cast<PlcStatus>(v.status);
  if (status != PlcStatus::kOk) {
    if (!block_is_zero(r)) return "non-OK status with a pose block: " + describe(v);
    if (status == PlcStatus::kNoLabel && v.label_count != 0)
      return "NO_LABEL with labels: " + describe(v);
  }
  // Only OK, NO_LABEL and BAD_INDEX (a SELECT past the end) describe a LOCATE's pair; an OK
  // without labels would be a RESET or RECIPE, which this test does not send.
  if (status != PlcStatus::kOk && status != PlcStatus::kNoLabel && status != PlcStatus::kBadIndex)
    return "";
  if ((status == PlcStatus::kOk && v.label_count == 0) || v.frame_seq == 0) return "";
  const auto ref = ledger.reference((v.frame_seq - 1) % scenes);
  if (!ref) return "";
  compared = true;
  if (v.label_count != ref->label_count)
    return "label_count is not that of the scene of frame_seq: " + describe(v);
  if (status == PlcStatus::kOk) {
    if (v.result_index >= v.label_count)
      return "OK with result_index >= label_count: " + describe(v);
    if (cv::norm(v.centroid_mm - ref->centroids[v.result_index]) > kSameMm)
      return "block is not label result_index of the scene of frame_seq: " + describe(v);
  }
  return "";
}

struct PollerTotals {
  std::atomic<long> reads{0}, read_errors{0}, checked{0};
};

void poller(int port, double hz, const std::atomic<bool>& stop, Ledger& ledger, std::size_t scenes,
            PollerTotals& totals) {
  itest::PlcClient client(port);
  if (!client.connected()) {
    ++totals.read_errors;
    ledger.fail("poller", "cannot connect");
    return;
  }
  const auto period =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / hz));
  auto next = Clock::now();
  std::uint16_t last_done = 0;
  while (!stop) {
    const auto r = client.read(100, 58);
    ++totals.reads;
    if (r.empty()) {
      ++totals.read_errors;
      ledger.fail("poller", "read of 100..157 failed");
    } else {
      const std::uint16_t done = r[reg::kDoneId - 100];
      // done_id only grows (a wrap 65535 -> 1 is allowed).
      if (done < last_done && !(last_done > 60000 && done < 5000))
        ledger.fail("pairing", "done_id went back from " + std::to_string(last_done) + " to " +
                                   std::to_string(done));
      last_done = done;
      bool compared = false;
      if (const auto e = check_snapshot(r, ledger, scenes, compared); !e.empty())
        ledger.fail("pairing", "poller: " + e);
      if (compared) ++totals.checked;
    }
    next += period;
    std::this_thread::sleep_until(next);
  }
}

/// The PLC: FC16 then FC3 of 100..157 every 2 ms until done_id is the request's.
class Plc {
 public:
  explicit Plc(int port) : client_(port) {}
  [[nodiscard]] bool connected() const { return client_.connected(); }
  std::uint16_t next_id() {
    id_ = static_cast<std::uint16_t>(id_ == 65535 ? 1 : id_ + 1);
    return id_;
  }
  /// The read in which done_id became `id`, and the time from the write to it; nullopt = lost.
  std::optional<std::pair<std::vector<std::uint16_t>, double>> run(std::uint16_t command,
                                                                   std::uint16_t argument,
                                                                   std::uint16_t id) {
    const auto t0 = Clock::now();
    if (!client_.send(command, argument, id)) return std::nullopt;
    const auto deadline = t0 + std::chrono::seconds(30);
    while (Clock::now() < deadline) {
      auto r = client_.read(100, 58);
      if (!r.empty() && r[reg::kDoneId - 100] == id)
        return std::pair{std::move(r),
                         std::chrono::duration<double, std::milli>(Clock::now() - t0).count()};
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return std::nullopt;
  }

 private:
  itest::PlcClient client_;
  std::uint16_t id_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  double seconds = 600;
  int pollers = 64;
  double poll_hz = 10;
  double max_rss_growth_pct = 5;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) {
      std::fprintf(stderr, "bench_load: %s needs a value\n", a.c_str());
      return 2;
    }
    const double value = std::atof(argv[++i]);
    if (a == "--seconds")
      seconds = value;
    else if (a == "--pollers")
      pollers = static_cast<int>(value);
    else if (a == "--poll-hz")
      poll_hz = value;
    else if (a == "--max-rss-growth")
      max_rss_growth_pct = value;
    else {
      std::fprintf(stderr, "bench_load: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (seconds <= 0 || pollers < 0 || poll_hz <= 0) {
    std::fprintf(stderr, "bench_load: --seconds and --poll-hz must be > 0, --pollers >= 0\n");
    return 2;
  }

  // --- scenes, config, daemon ---
  itest::TempDir dir;
  const auto specs = scene_specs();
  const auto rig = labelpose::testing::RigGeometry::close();
  std::vector<std::vector<labelpose::testing::TruthLabel>> truth;
  for (std::size_t i = 0; i < specs.size(); ++i) {
    const auto scene = labelpose::testing::render_scene(rig, {}, specs[i], 2000 + i);
    const fs::path d = fs::path(dir.path()) / "scenes" / ("00" + std::to_string(i));
    fs::create_directories(d);
    cv::imwrite((d / "left.png").string(), scene.left);
    cv::imwrite((d / "right.png").string(), scene.right);
    if (i == 0) (void)labelpose::save_stereo_calibration(scene.calib, dir.file("calib.yaml"));
    truth.push_back(scene.labels);
  }
  const std::string config =
      itest::write_config(dir.path(), "load.yaml", "log:\n  level: warn\nhttp:\n  enabled: false\n",
                          "  max_clients: " + std::to_string(pollers + 8) + "\n");
  itest::DaemonProcess daemon(dir.path());
  if (!daemon.start(config)) {
    std::fprintf(stderr, "bench_load: labelposed did not become ready:\n%s\n",
                 daemon.log().c_str());
    return 1;
  }
  const pid_t pid = daemon.pid();
  std::printf(
      "bench_load: labelposed pid %d on 127.0.0.1:%d; %d pollers at %.0f Hz, 1 PLC, %.0f s, "
      "scenes with 3/0/2/1 labels\n",
      static_cast<int>(pid), daemon.port(), pollers, poll_hz, seconds);
  std::fflush(stdout);

  Ledger ledger(specs.size());
  PollerTotals totals;
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  for (int i = 0; i < pollers; ++i)
    threads.emplace_back(poller, daemon.port(), poll_hz, std::cref(stop), std::ref(ledger),
                         specs.size(), std::ref(totals));

  // --- RSS every second (printed every 10 s), on its own thread ---
  std::vector<std::pair<double, long>> rss;  // (s since start, kB)
  std::mutex rss_mutex;
  const auto t_start = Clock::now();
  std::thread sampler([&] {
    auto next = t_start;
    for (long n = 0; !stop; ++n) {
      const long kb = vm_rss_kb(pid);
      const double t = std::chrono::duration<double>(Clock::now() - t_start).count();
      {
        std::lock_guard lock(rss_mutex);
        rss.emplace_back(t, kb);
      }
      if (n % 10 == 0) {
        std::printf("RSS at %4.0f s: %ld kB\n", t, kb);
        std::fflush(stdout);
      }
      next += std::chrono::seconds(1);
      while (!stop && Clock::now() < next)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });

  // --- the PLC ---
  Plc plc(daemon.port());
  if (!plc.connected()) {
    ledger.fail("lost", "the PLC cannot connect");
  }
  std::vector<double> locate_ms, select_ms, cycle_ms;
  long locates = 0, selects = 0, busy = 0, lost = 0, no_label = 0;
  std::uint32_t last_frame_seq = 0;
  const auto t_end =
      t_start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  while (plc.connected() && Clock::now() < t_end) {
    const std::uint16_t id = plc.next_id();
    const auto done = plc.run(1, 0, id);
    ++locates;
    if (!done) {
      ++lost;
      ledger.fail("lost", "LOCATE " + std::to_string(id) + ": no done_id within 30 s");
      continue;
    }
    const auto& [r, ms] = *done;
    const auto v = itest::decode_view(r, labelpose::protocol::WordOrder::kBig);
    if (v.ack_id != id) {
      ++lost;
      ledger.fail("lost", "LOCATE " + std::to_string(id) + ": ack_id " + std::to_string(v.ack_id) +
                              " in the read where done_id is the request's");
    }
    if (v.status == static_cast<std::uint16_t>(PlcStatus::kBusy)) {
      ++busy;
      continue;
    }
    if (v.status != static_cast<std::uint16_t>(PlcStatus::kOk) &&
        v.status != static_cast<std::uint16_t>(PlcStatus::kNoLabel)) {
      ledger.fail("status", "LOCATE: " + describe(v));
      continue;
    }
    locate_ms.push_back(ms);
    cycle_ms.push_back(v.cycle_ms);
    if (v.frame_seq <= last_frame_seq)
      ledger.fail("pairing", "LOCATE frame_seq not newer than " + std::to_string(last_frame_seq) +
                                 ": " + describe(v));
    last_frame_seq = v.frame_seq;
    if (v.frame_seq == 0) {
      ledger.fail("pairing", "LOCATE with frame_seq 0: " + describe(v));
      continue;
    }
    const std::size_t scene = (v.frame_seq - 1) % specs.size();
    if (v.status == static_cast<std::uint16_t>(PlcStatus::kNoLabel)) {
      ++no_label;
      if (v.label_count != 0 || !block_is_zero(r))
        ledger.fail("pairing", "NO_LABEL with a result: " + describe(v));
    }
    // SELECT label_count (BAD_INDEX), then SELECT 0 .. label_count - 1 (label k of this LOCATE),
    // then one of them again, so the block the pollers read while the next LOCATE runs is a
    // pose they can check against the scene of its frame_seq.
    Reference got{v.label_count, {}};
    bool select_ok = true;
    std::vector<std::uint16_t> order{v.label_count};
    for (std::uint16_t k = 0; k < v.label_count; ++k) order.push_back(k);
    if (v.label_count > 0) order.push_back(static_cast<std::uint16_t>(locates % v.label_count));
    for (const std::uint16_t k : order) {
      if (Clock::now() > t_end + std::chrono::seconds(60)) break;
      const std::uint16_t sid = plc.next_id();
      const auto sel = plc.run(2, k, sid);
      ++selects;
      if (!sel) {
        ++lost;
        select_ok = false;
        ledger.fail("lost", "SELECT " + std::to_string(sid) + ": no done_id within 30 s");
        break;
      }
      const auto s = itest::decode_view(sel->first, labelpose::protocol::WordOrder::kBig);
      select_ms.push_back(sel->second);
      if (s.ack_id != sid) {
        ++lost;
        ledger.fail("lost",
                    "SELECT " + std::to_string(sid) + ": ack_id " + std::to_string(s.ack_id));
      }
      if (s.status == static_cast<std::uint16_t>(PlcStatus::kBusy)) {
        ++busy;
        select_ok = false;
        break;
      }
      // A SELECT past the end (BAD_INDEX) carries no pose: frame_seq and cycle_ms read 0 too.
      std::string wrong;
      if (s.label_count != v.label_count) {
        wrong = "label_count differs from its LOCATE's";
      } else if (k < v.label_count) {
        if (s.status != static_cast<std::uint16_t>(PlcStatus::kOk) || s.result_index != k)
          wrong = "not OK with result_index k";
        else if (s.frame_seq != v.frame_seq || s.cycle_ms != v.cycle_ms)
          wrong = "frame_seq/cycle_ms differ from its LOCATE's";
        else if (k == 0 && cv::norm(s.centroid_mm - v.centroid_mm) > kSameMm)
          wrong = "SELECT 0 is not the LOCATE's block";
        else if (got.centroids.size() < v.label_count)
          got.centroids.push_back(s.centroid_mm);
        else if (cv::norm(s.centroid_mm - got.centroids[k]) > kSameMm)
          wrong = "SELECT k again gives another label";
      } else if (s.status != static_cast<std::uint16_t>(PlcStatus::kBadIndex) ||
                 !block_is_zero(sel->first)) {
        wrong = "SELECT label_count is not BAD_INDEX with a zero block";
      }
      if (!wrong.empty()) {
        select_ok = false;
        ledger.fail("pairing", "SELECT " + std::to_string(k) + " of LOCATE " + std::to_string(id) +
                                   ": " + wrong + ": " + describe(s));
      }
    }
    if (!select_ok || got.centroids.size() != got.label_count) continue;
    if (const auto ref = ledger.reference(scene)) {
      bool same = ref->label_count == got.label_count;
      for (std::size_t k = 0; same && k < got.centroids.size(); ++k)
        same = cv::norm(got.centroids[k] - ref->centroids[k]) <= kSameMm;
      if (!same)
        ledger.fail("pairing", "LOCATE " + std::to_string(id) +
                                   " differs from the result of scene " + std::to_string(scene) +
                                   ": " + describe(v));
    } else {
      // First sight of the scene: every label must be a distinct label of its truth.
      std::vector<bool> used(truth[scene].size(), false);
      bool fits =
          got.label_count <= truth[scene].size() && (got.label_count > 0) == !truth[scene].empty();
      for (const auto& c : got.centroids) {
        const auto [t, d] = itest::nearest_truth(truth[scene], c);
        if (t < 0 || d > kTruthMm || used[static_cast<std::size_t>(t)])
          fits = false;
        else
          used[static_cast<std::size_t>(t)] = true;
      }
      if (!fits)
        ledger.fail("pairing", "LOCATE " + std::to_string(id) +
                                   " does not fit the truth of scene " + std::to_string(scene) +
                                   " (frame_seq " + std::to_string(v.frame_seq) + ")");
      else {
        std::printf("scene %zu (frame_seq %u): %u of %zu labels found, reference kept\n", scene,
                    v.frame_seq, got.label_count, truth[scene].size());
        ledger.set_reference(scene, got);
      }
    }
  }
  const double ran_s = std::chrono::duration<double>(Clock::now() - t_start).count();
  stop = true;
  for (auto& t : threads) t.join();
  sampler.join();
  const long rss_end = vm_rss_kb(pid);
  daemon.send_signal(SIGTERM);
  const auto exit_status = daemon.wait_exit(std::chrono::seconds(20));

  // --- figures ---
  const double warmup_s = std::min(std::max(10.0, seconds / 10), ran_s / 2);
  const double half_s = (warmup_s + ran_s) / 2;
  long rss_warm = 0, rss_late = rss_end, rss_max = rss_end;  // peaks of the two halves, overall
  for (const auto& [t, kb] : rss) {
    if (t >= warmup_s && t < half_s) rss_warm = std::max(rss_warm, kb);
    if (t >= half_s) rss_late = std::max(rss_late, kb);
    rss_max = std::max(rss_max, kb);
  }
  const double growth_pct =
      rss_warm > 0 ? 100.0 * double(rss_late - rss_warm) / double(rss_warm) : 0;
  auto failures = ledger.failures();
  if (growth_pct >= max_rss_growth_pct) failures["rss growth"] += 1;
  if (!exit_status || *exit_status != 0) failures["daemon exit"] += 1;
  long wrong_pairings = failures.count("pairing") ? failures["pairing"] : 0;
  long lost_total = failures.count("lost") ? failures["lost"] : 0;
  long failure_total = 0;
  for (const auto& [k, n] : failures) failure_total += n;

  std::printf("requests: %ld LOCATE (%ld NO_LABEL), %ld SELECT, %ld BUSY, %ld lost, %.0f s\n",
              locates, no_label, selects, busy, lost, ran_s);
  std::printf(
      "status reads by %d pollers: %ld (%.1f/s), %ld failed, %ld checked against the scene "
      "of their frame_seq\n",
      pollers, totals.reads.load(), double(totals.reads.load()) / ran_s, totals.read_errors.load(),
      totals.checked.load());
  std::printf("LOCATE trigger -> done_id (ms): median %.1f  p99 %.1f  max %.1f\n",
              percentile(locate_ms, 0.5), percentile(locate_ms, 0.99), percentile(locate_ms, 1.0));
  std::printf("SELECT trigger -> done_id (ms): median %.1f  p99 %.1f  max %.1f\n",
              percentile(select_ms, 0.5), percentile(select_ms, 0.99), percentile(select_ms, 1.0));
  std::printf("cycle_ms register (ms): median %.0f  p99 %.0f\n", percentile(cycle_ms, 0.5),
              percentile(cycle_ms, 0.99));
  std::printf(
      "RSS: peak %ld kB over %.0f-%.0f s (after warm-up), peak %ld kB over %.0f-%.0f s, %ld kB "
      "at the end, max %ld kB: %+.2f %% (limit %.0f %%)\n",
      rss_warm, warmup_s, half_s, rss_late, half_s, ran_s, rss_end, rss_max, growth_pct,
      max_rss_growth_pct);
  std::printf("daemon exit after SIGTERM: %s\n",
              exit_status ? std::to_string(*exit_status).c_str() : "none within 20 s");
  for (const auto& [k, n] : failures) std::printf("FAILED: %s x %ld\n", k.c_str(), n);

  char result[400];
  std::snprintf(
      result, sizeof result,
      "%s: %ld wrong pairings, %ld lost; LOCATE median %.0f ms p99 %.0f ms, SELECT median "
      "%.1f ms p99 %.1f ms; RSS %.1f → %.1f MB (%+.1f %%)%s",
      failure_total == 0 ? "ok" : "**FAILED**", wrong_pairings, lost_total,
      percentile(locate_ms, 0.5), percentile(locate_ms, 0.99), percentile(select_ms, 0.5),
      percentile(select_ms, 0.99), double(rss_warm) / 1024, double(rss_late) / 1024, growth_pct,
      busy > 0 ? (", " + std::to_string(busy) + " BUSY").c_str() : "");
  std::printf(
      "reliability-row: | load test (%.0f s) | %d status pollers (FC3 of 100..157) at %.0f Hz + 1 "
      "PLC "
      "running LOCATE/SELECT back to back: pairings, lost requests, RSS | %d Modbus clients | %ld "
      "requests (%ld LOCATE, %ld SELECT), %ld status reads | %.0f s | – | %s |\n",
      seconds, pollers, poll_hz, pollers + 1, locates + selects, locates, selects,
      totals.reads.load(), ran_s, result);
  return failure_total == 0 ? 0 : 1;
}
