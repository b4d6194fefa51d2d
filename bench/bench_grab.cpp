// SPDX-License-Identifier: Apache-2.0
// bench_grab: software-triggered pairs from two loopback GigE fake cameras: pairs per second and
// request-to-pair latency. Run as root (it makes its own network namespace):
//   build/bin/bench_grab [--pairs N] [--width W --height H]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "drivers/aravis_source.hpp"
#include "fake_cameras.hpp"

namespace ld = labelpose::drivers;
namespace lt = labelpose::test;

int main(int argc, char** argv) {
  int pairs = 200;
  int width = 640;
  int height = 480;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--pairs") pairs = std::atoi(argv[i + 1]);
    if (a == "--width") width = std::atoi(argv[i + 1]);
    if (a == "--height") height = std::atoi(argv[i + 1]);
  }
  if (const std::string e = lt::enter_private_network(); !e.empty()) {
    std::fprintf(stderr, "bench_grab: %s\n", e.c_str());
    return 2;
  }
  lt::FakeCameraProcess left(lt::kLeftAddress, "BL01");
  lt::FakeCameraProcess right(lt::kRightAddress, "BR01");
  if (auto e = left.start(); !e.empty()) return std::fprintf(stderr, "%s\n", e.c_str()), 2;
  if (auto e = right.start(); !e.empty()) return std::fprintf(stderr, "%s\n", e.c_str()), 2;

  ld::AravisStereoOptions o;
  o.left.address = lt::kLeftAddress;
  o.right.address = lt::kRightAddress;
  o.left.region = {0, 0, width, height};
  o.right.region = {0, 0, width, height};
  ld::AravisStereoSource source(o);
  if (auto e = source.open(); !e.empty()) return std::fprintf(stderr, "%s\n", e.c_str()), 2;
  if (auto e = source.start(); !e.empty()) return std::fprintf(stderr, "%s\n", e.c_str()), 2;

  std::vector<double> latency_ms;
  // The fakes stamp frames with the host wall clock when they fill them, so "now - newest
  // timestamp" at grab return is transfer + reassembly + conversion + pairing: the driver's share.
  std::vector<double> after_frame_ms;
  int failures = 0;
  using Clock = std::chrono::steady_clock;
  const auto t_begin = Clock::now();
  for (int k = 0; k < pairs; ++k) {
    const auto t0 = Clock::now();
    auto r = source.grab(std::chrono::milliseconds(2000));
    const auto t1 = Clock::now();
    if (std::holds_alternative<ld::GrabError>(r)) {
      ++failures;
      continue;
    }
    latency_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    const auto& f = std::get<ld::StereoFrame>(r);
    const auto now_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::system_clock::now().time_since_epoch())
                            .count();
    after_frame_ms.push_back(
        static_cast<double>(now_ns - std::max(f.left.timestamp_ns, f.right.timestamp_ns)) / 1e6);
  }
  const double total_s = std::chrono::duration<double>(Clock::now() - t_begin).count();
  const auto c = source.counters();
  source.close();
  if (latency_ms.empty()) {
    std::fprintf(stderr, "bench_grab: no pair succeeded\n");
    return 1;
  }
  const auto at_of = [](std::vector<double>& v, double q) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
  };
  const auto at = [&](double q) { return at_of(latency_ms, q); };
  std::printf("bench_grab: software trigger, 2 loopback GigE fakes, %dx%d Mono8, %d requests\n",
              width, height, pairs);
  std::printf("  pairs/s            %.1f\n", static_cast<double>(latency_ms.size()) / total_s);
  std::printf("  latency median ms  %.1f\n", at(0.5));
  std::printf("  latency p99 ms     %.1f\n", at(0.99));
  std::printf("  latency max ms     %.1f\n", latency_ms.back());
  std::printf("  frame-to-pair median ms %.2f, p99 %.2f (driver share, see above)\n",
              at_of(after_frame_ms, 0.5), at_of(after_frame_ms, 0.99));
  std::printf("  failed grabs %d, incomplete frames %llu, unpaired frames %llu\n", failures,
              static_cast<unsigned long long>(c.incomplete_frames),
              static_cast<unsigned long long>(c.unpaired_frames));
  return 0;
}
