// SPDX-License-Identifier: Apache-2.0
// AravisStereoSource: synchronized pairs from two GenICam cameras (GigE Vision / USB3 Vision).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include "drivers/stereo_source.hpp"

namespace labelpose::drivers {

/// Sensor region in pixels; width/height 0 = the full sensor (after binning).
struct RegionOptions {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
};

/// One camera. YAML: `cameras.left: {id: "...", exposure_us: 8000, ...}`. Exactly one of id,
/// serial, address selects the camera (`labelpose cameras` lists all three).
struct AravisCameraOptions {
  std::string id;       ///< Aravis device id, e.g. "Basler-21234567"
  std::string serial;   ///< serial number, matched against the discovered devices
  std::string address;  ///< IPv4 address of a GigE camera, e.g. "192.168.10.11"
  /// Camera pixel format: Mono8 | RGB8 | BayerRG8 | BayerBG8 | BayerGR8 | BayerGB8.
  std::string pixel_format = "Mono8";
  /// What grab() delivers: "gray" (CV_8UC1) or "bgr" (CV_8UC3); Bayer is demosaiced to it.
  std::string output = "gray";
  RegionOptions region;
  int binning = 1;                ///< same factor in x and y; 1 = off (set only where supported)
  double exposure_us = 10000;     ///< exposure time in microseconds; 0 = leave the camera's value
  double gain_db = 0;             ///< analog gain in dB; < 0 = leave the camera's value
  double frame_rate = 0;          ///< frames/s for freerun; 0 = leave the camera's value
  int packet_size = 0;            ///< GigE stream packet size in bytes; 0 = leave / negotiate
  std::int64_t packet_delay = 0;  ///< GigE inter-packet delay in ns; 0 = none
  bool auto_packet_size = true;   ///< GigE: negotiate the largest packet size the path carries
  /// GenICam features set by name after everything above, in name order, value as text
  /// (e.g. {"BalanceWhiteAuto": "Off", "LineDebouncerTime": "10"}). Unknown or read-only
  /// names are an open() error.
  std::map<std::string, std::string> features;

  /// "" when valid, else a message naming the key under `prefix` (e.g. "cameras.left").
  [[nodiscard]] std::string validate(const std::string& prefix) const;
};

/// Both cameras and how they are synchronized. YAML: the `cameras:` map with `driver: aravis`.
struct AravisStereoOptions {
  AravisCameraOptions left;
  AravisCameraOptions right;
  /// software: grab() triggers both cameras and pairs the frames of that request.
  /// hardware: an external line triggers both; frames are paired by timestamp.
  /// freerun:  both run at frame_rate; grab() returns the latest pair within the tolerance.
  std::string trigger = "software";
  std::string trigger_source = "Line0";  ///< input line for trigger: hardware
  double sync_tolerance_ms = 5.0;        ///< hardware/freerun: max |t_left - t_right|
  int buffer_count = 8;                  ///< stream buffers per camera
  /// A camera that sent no frame for this long while streaming is probed over its control
  /// channel, and declared lost if it does not answer (as it is on Aravis's "control-lost").
  int timeout_ms = 2000;
  int reconnect_min_ms = 200;   ///< first reconnect attempt after loss
  int reconnect_max_ms = 5000;  ///< back-off doubles up to this

  /// "" when valid, else a message naming the offending key (e.g. "cameras.trigger: ...").
  [[nodiscard]] std::string validate() const;
};

/// Thread context: open/start/grab/stop/close from one owning thread. state(), counters() and
/// settings_json() from any thread. Internally each camera has a stream-polling thread (copies
/// finished buffers into a bounded queue, never blocks on the pairing side) and, while lost, a
/// reconnect thread; see docs/cameras.md.
class AravisStereoSource : public StereoSource {
 public:
  explicit AravisStereoSource(AravisStereoOptions options);
  ~AravisStereoSource() override;
  AravisStereoSource(const AravisStereoSource&) = delete;
  AravisStereoSource& operator=(const AravisStereoSource&) = delete;

  std::string open() override;
  std::string start() override;
  GrabResult grab(std::chrono::milliseconds timeout) override;
  void stop() override;
  void close() override;
  [[nodiscard]] SourceState state() const override;
  [[nodiscard]] SourceCounters counters() const override;
  [[nodiscard]] std::string settings_json() const override;
  [[nodiscard]] std::string last_loss() const override;

  /// Reads a GenICam feature of the left (`right == false`) or right camera as text into `value`.
  /// Returns "" or an error message (unknown feature, not connected). Owning thread only.
  std::string read_feature(bool right, const std::string& name, std::string& value);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace labelpose::drivers
