// SPDX-License-Identifier: Apache-2.0
// DaemonMetrics: labelposed's counters and histograms in the Prometheus text format (/metrics).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "drivers/stereo_source.hpp"
#include "pipeline/label_pose.hpp"
#include "protocol/plc_server.hpp"
#include "protocol/register_map.hpp"

namespace prometheus {
class Counter;
class Gauge;
class Histogram;
class Registry;
}  // namespace prometheus

namespace labelpose::server {

/// What a scrape reads from the daemon's published snapshots (no thread's state is touched).
struct ScrapeInputs {
  drivers::SourceCounters camera;  ///< totals of the current source (reset when it is replaced)
  bool camera_up = false;
  protocol::PlcServerCounters modbus;
  bool modbus_up = false;
  double uptime_s = 0;
};

/// The metrics, on prometheus-cpp's core registry. Every series is created in the constructor,
/// so recording is an atomic add (and a histogram's own short lock): the worker never waits for
/// a scrape to be encoded.
/// Thread context: record_*() from the worker (or any thread); scrape() from HTTP threads.
class DaemonMetrics {
 public:
  DaemonMetrics();
  ~DaemonMetrics();
  DaemonMetrics(const DaemonMetrics&) = delete;
  DaemonMetrics& operator=(const DaemonMetrics&) = delete;

  /// One answered request with its PLC status; `cycle_ms` and `timing` only for a LOCATE that
  /// reached the worker (nullptr / negative when not measured).
  void record_request(protocol::PlcStatus status, double cycle_ms, const StageTimings* timing);

  /// The text exposition format 0.0.4 of every series, counters mirrored from `in` first.
  [[nodiscard]] std::string scrape(const ScrapeInputs& in);

  /// Requests recorded per status (index = PlcStatus value), for the status page.
  [[nodiscard]] std::vector<std::pair<std::string, std::uint64_t>> requests_by_status() const;

 private:
  /// A counter that follows a total kept elsewhere (e.g. by the camera source); a smaller total
  /// means the source was replaced, and its count starts again from there.
  struct Mirror {
    prometheus::Counter* counter = nullptr;
    std::uint64_t last = 0;
    void follow(std::uint64_t total);
  };

  std::unique_ptr<prometheus::Registry> registry_;
  std::vector<prometheus::Counter*> requests_;  ///< per PlcStatus value
  prometheus::Histogram* cycle_seconds_ = nullptr;
  std::vector<prometheus::Histogram*>
      stage_seconds_;        ///< detect, match, reconstruct, refine, total
  std::mutex scrape_mutex_;  ///< between HTTP threads only: mirrors and gauges
  Mirror camera_pairs_, camera_incomplete_, camera_timeouts_, camera_reconnects_, camera_unpaired_;
  Mirror modbus_accepted_, modbus_rejected_, modbus_requests_, modbus_malformed_,
      modbus_idle_timeouts_;
  prometheus::Gauge* camera_up_ = nullptr;
  prometheus::Gauge* modbus_up_ = nullptr;
  prometheus::Gauge* modbus_clients_ = nullptr;
  prometheus::Gauge* uptime_ = nullptr;
};

}  // namespace labelpose::server
