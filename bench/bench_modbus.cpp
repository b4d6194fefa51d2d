// SPDX-License-Identifier: Apache-2.0
// Modbus handshake latency over loopback (write 0..2 -> done_id) with a daemon that answers at
// once: the protocol's own share of trigger-to-done_id, without capture or pipeline.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "fake_daemon.hpp"
#include "protocol/plc_client.hpp"

using namespace labelpose::protocol;

int main(int argc, char** argv) {
  const int requests = argc > 1 ? std::atoi(argv[1]) : 1000;
  const int poll_ms = argc > 2 ? std::atoi(argv[2]) : 0;
  test::FakeDaemon daemon;
  ModbusOptions options;
  options.listen = "127.0.0.1";
  options.port = 0;
  PlcServer server(options, daemon);
  if (auto st = server.start(); !st) {
    std::fprintf(stderr, "bench_modbus: %s\n", st.error().c_str());
    return 2;
  }
  daemon.run_auto(server, 3);
  PlcClient client;
  if (auto st = client.connect("127.0.0.1", server.bound_port(), 1, 5000); !st) {
    std::fprintf(stderr, "bench_modbus: %s\n", st.error().c_str());
    return 2;
  }
  std::vector<double> ms;
  ms.reserve(static_cast<std::size_t>(requests));
  int failed = 0;
  for (int i = 0; i < requests; ++i) {
    const auto id = static_cast<std::uint16_t>(i % 65535 + 1);
    const auto t0 = std::chrono::steady_clock::now();
    auto r = client.run(Command::kLocate, 0, id, WordOrder::kBig, poll_ms, 5000);
    const auto t1 = std::chrono::steady_clock::now();
    if (!r || r->status != 0) ++failed;
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  std::printf("bench_modbus: %d LOCATE handshakes over loopback, poll every %d ms, %d failed\n",
              requests, poll_ms, failed);
  std::printf("  write->done_id ms: median %.3f  p99 %.3f  max %.3f\n", ms[ms.size() / 2],
              ms[std::min(ms.size() - 1, ms.size() * 99 / 100)], ms.back());
  std::printf("  max RSS %ld kB (server, fake daemon and client in one process)\n",
              usage.ru_maxrss);
  return failed == 0 ? 0 : 1;
}
