// SPDX-License-Identifier: Apache-2.0
// The metric families of labelposed and their text exposition.
#include "server/metrics.hpp"

#include <prometheus/counter.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>

#include <array>
#include <sstream>

namespace labelpose::server {

namespace {

constexpr std::array<protocol::PlcStatus, 7> kStatuses = {protocol::PlcStatus::kOk,
                                                          protocol::PlcStatus::kBusy,
                                                          protocol::PlcStatus::kNoLabel,
                                                          protocol::PlcStatus::kCameraError,
                                                          protocol::PlcStatus::kPipelineError,
                                                          protocol::PlcStatus::kBadCommand,
                                                          protocol::PlcStatus::kBadIndex};

constexpr std::array<const char*, 5> kStages = {"detect", "match", "reconstruct", "refine",
                                                "total"};

prometheus::Counter& counter(prometheus::Registry& r, const std::string& name,
                             const std::string& help) {
  return prometheus::BuildCounter().Name(name).Help(help).Register(r).Add({});
}

prometheus::Gauge& gauge(prometheus::Registry& r, const std::string& name,
                         const std::string& help) {
  return prometheus::BuildGauge().Name(name).Help(help).Register(r).Add({});
}

}  // namespace

void DaemonMetrics::Mirror::follow(std::uint64_t total) {
  const std::uint64_t delta = total >= last ? total - last : total;
  if (delta > 0) counter->Increment(static_cast<double>(delta));
  last = total;
}

DaemonMetrics::DaemonMetrics() : registry_(std::make_unique<prometheus::Registry>()) {
  auto& r = *registry_;
  auto& requests = prometheus::BuildCounter()
                       .Name("labelpose_requests_total")
                       .Help("PLC requests answered, by the status the PLC read")
                       .Register(r);
  for (const auto s : kStatuses)
    requests_.push_back(&requests.Add({{"status", std::string(protocol::status_name(s))}}));

  // Trigger to result; the sample scenes take 0.2-1 s, a camera timeout 2 s.
  cycle_seconds_ = &prometheus::BuildHistogram()
                        .Name("labelpose_cycle_time_seconds")
                        .Help("LOCATE trigger to result (the cycle_ms register), seconds")
                        .Register(r)
                        .Add({}, prometheus::Histogram::BucketBoundaries{
                                     0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1, 1.5, 2, 3, 5, 10});
  auto& stages = prometheus::BuildHistogram()
                     .Name("labelpose_stage_duration_seconds")
                     .Help("Pipeline time per stage of one LOCATE, seconds")
                     .Register(r);
  for (const char* stage : kStages)
    stage_seconds_.push_back(&stages.Add(
        {{"stage", stage}},
        prometheus::Histogram::BucketBoundaries{0.005, 0.01, 0.025, 0.05, 0.1, 0.2, 0.5, 1, 2, 5}));

  camera_pairs_.counter =
      &counter(r, "labelpose_camera_pairs_total", "Stereo pairs delivered by the cameras");
  camera_incomplete_.counter = &counter(r, "labelpose_camera_incomplete_frames_total",
                                        "Frames that arrived incomplete (lost packets)");
  camera_timeouts_.counter = &counter(r, "labelpose_camera_timeouts_total", "Grabs that timed out");
  camera_reconnects_.counter =
      &counter(r, "labelpose_camera_reconnects_total", "Camera reconnections after a loss");
  camera_unpaired_.counter =
      &counter(r, "labelpose_camera_unpaired_frames_total", "Frames dropped for lack of a partner");
  modbus_accepted_.counter =
      &counter(r, "labelpose_modbus_connections_accepted_total", "Modbus TCP connections accepted");
  modbus_rejected_.counter = &counter(r, "labelpose_modbus_connections_rejected_total",
                                      "Modbus TCP connections refused (allowlist, max_clients)");
  modbus_requests_.counter =
      &counter(r, "labelpose_modbus_frames_total", "Well-formed Modbus requests answered");
  modbus_malformed_.counter = &counter(r, "labelpose_modbus_malformed_frames_total",
                                       "Connections closed for a malformed frame");
  modbus_idle_timeouts_.counter =
      &counter(r, "labelpose_modbus_idle_timeouts_total", "Connections closed for silence");
  camera_up_ = &gauge(r, "labelpose_camera_up", "1 while the cameras deliver pairs");
  modbus_up_ = &gauge(r, "labelpose_modbus_up", "1 while the Modbus listener runs");
  modbus_clients_ = &gauge(r, "labelpose_modbus_clients", "Modbus TCP connections open now");
  uptime_ = &gauge(r, "labelpose_uptime_seconds", "Seconds since labelposed started");
}

DaemonMetrics::~DaemonMetrics() = default;

void DaemonMetrics::record_request(protocol::PlcStatus status, double cycle_ms,
                                   const StageTimings* timing) {
  const auto index = static_cast<std::size_t>(status);
  if (index < requests_.size()) requests_[index]->Increment();
  if (cycle_ms >= 0) cycle_seconds_->Observe(cycle_ms / 1000.0);
  if (timing != nullptr) {
    const std::array<double, 5> ms = {timing->detect_ms, timing->match_ms, timing->reconstruct_ms,
                                      timing->refine_ms, timing->total_ms};
    for (std::size_t i = 0; i < ms.size(); ++i) stage_seconds_[i]->Observe(ms[i] / 1000.0);
  }
}

std::vector<std::pair<std::string, std::uint64_t>> DaemonMetrics::requests_by_status() const {
  std::vector<std::pair<std::string, std::uint64_t>> out;
  for (std::size_t i = 0; i < kStatuses.size(); ++i)
    out.emplace_back(std::string(protocol::status_name(kStatuses[i])),
                     static_cast<std::uint64_t>(requests_[i]->Value()));
  return out;
}

std::string DaemonMetrics::scrape(const ScrapeInputs& in) {
  std::ostringstream text;
  {
    std::lock_guard lock(scrape_mutex_);
    camera_pairs_.follow(in.camera.pairs);
    camera_incomplete_.follow(in.camera.incomplete_frames);
    camera_timeouts_.follow(in.camera.timeouts);
    camera_reconnects_.follow(in.camera.reconnects);
    camera_unpaired_.follow(in.camera.unpaired_frames);
    modbus_accepted_.follow(in.modbus.accepted);
    modbus_rejected_.follow(in.modbus.rejected);
    modbus_requests_.follow(in.modbus.requests);
    modbus_malformed_.follow(in.modbus.malformed_frames);
    modbus_idle_timeouts_.follow(in.modbus.idle_timeouts);
    camera_up_->Set(in.camera_up ? 1 : 0);
    modbus_up_->Set(in.modbus_up ? 1 : 0);
    modbus_clients_->Set(static_cast<double>(in.modbus.clients));
    uptime_->Set(in.uptime_s);
  }
  prometheus::TextSerializer().Serialize(text, registry_->Collect());
  return text.str();
}

}  // namespace labelpose::server
