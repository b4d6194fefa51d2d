// SPDX-License-Identifier: Apache-2.0
// AravisStereoSource: two GenICam cameras through Aravis, paired by request or by timestamp.
#include "drivers/aravis_source.hpp"

#include <cmath>

namespace labelpose::drivers {

std::string AravisCameraOptions::validate(const std::string& prefix) const {
  const int selectors = int(!id.empty()) + int(!serial.empty()) + int(!address.empty());
  if (selectors != 1) return prefix + ": give exactly one of id, serial, address";
  static const char* kFormats[] = {"Mono8", "RGB8", "BayerRG8", "BayerBG8", "BayerGR8", "BayerGB8"};
  bool known = false;
  for (const char* f : kFormats) known = known || pixel_format == f;
  if (!known) {
    return prefix + ".pixel_format: expected Mono8, RGB8, BayerRG8, BayerBG8, BayerGR8 or " +
           "BayerGB8, got '" + pixel_format + "'";
  }
  if (output != "gray" && output != "bgr") {
    return prefix + ".output: expected 'gray' or 'bgr', got '" + output + "'";
  }
  if (region.x < 0 || region.y < 0 || region.width < 0 || region.height < 0) {
    return prefix + ".region: x, y, width, height must be >= 0";
  }
  if (binning < 1 || binning > 16) return prefix + ".binning: expected 1..16";
  if (!(exposure_us >= 0) || !std::isfinite(exposure_us)) {
    return prefix + ".exposure_us: expected a number >= 0 (0 = leave the camera's value)";
  }
  if (!std::isfinite(gain_db)) return prefix + ".gain_db: expected a number";
  if (!(frame_rate >= 0) || !std::isfinite(frame_rate)) {
    return prefix + ".frame_rate: expected a number >= 0 (0 = leave the camera's value)";
  }
  if (packet_size < 0 || packet_size > 65535) return prefix + ".packet_size: expected 0..65535";
  if (packet_delay < 0) return prefix + ".packet_delay: expected ns >= 0";
  for (const auto& [name, value] : features) {
    if (name.empty()) return prefix + ".features: empty feature name";
  }
  return "";
}

std::string AravisStereoOptions::validate() const {
  if (auto e = left.validate("cameras.left"); !e.empty()) return e;
  if (auto e = right.validate("cameras.right"); !e.empty()) return e;
  if (trigger != "software" && trigger != "hardware" && trigger != "freerun") {
    return "cameras.trigger: expected software, hardware or freerun, got '" + trigger + "'";
  }
  if (trigger == "hardware" && trigger_source.empty()) {
    return "cameras.trigger_source: required for trigger: hardware (e.g. Line0)";
  }
  if (!(sync_tolerance_ms > 0) || !std::isfinite(sync_tolerance_ms)) {
    return "cameras.sync_tolerance_ms: expected a number > 0";
  }
  if (buffer_count < 2 || buffer_count > 256) return "cameras.buffer_count: expected 2..256";
  if (timeout_ms < 10) return "cameras.timeout_ms: expected >= 10";
  if (reconnect_min_ms < 1) return "cameras.reconnect_min_ms: expected >= 1";
  if (reconnect_max_ms < reconnect_min_ms) {
    return "cameras.reconnect_max_ms: expected >= reconnect_min_ms";
  }
  return "";
}

struct AravisStereoSource::Impl {
  AravisStereoOptions options;
};

AravisStereoSource::AravisStereoSource(AravisStereoOptions options)
    : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
}
AravisStereoSource::~AravisStereoSource() = default;
std::string AravisStereoSource::open() { return "aravis: not implemented yet"; }
std::string AravisStereoSource::start() { return "aravis: not implemented yet"; }
GrabResult AravisStereoSource::grab(std::chrono::milliseconds /*timeout*/) {
  return GrabError{GrabErrorCode::kNotStreaming, "aravis: not implemented yet"};
}
void AravisStereoSource::stop() {}
void AravisStereoSource::close() {}
SourceState AravisStereoSource::state() const { return SourceState::kClosed; }
SourceCounters AravisStereoSource::counters() const { return {}; }
std::string AravisStereoSource::settings_json() const { return "{}"; }
std::string AravisStereoSource::read_feature(bool, const std::string&, std::string&) {
  return "aravis: not implemented yet";
}

}  // namespace labelpose::drivers
