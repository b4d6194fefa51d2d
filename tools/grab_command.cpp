// SPDX-License-Identifier: Apache-2.0
// `labelpose grab`: record pairs through the configured cameras (calibration and test images).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>

#include "config/daemon_config.hpp"
#include "drivers/image_codecs.hpp"
#include "drivers/json_text.hpp"
#include "drivers/source_factory.hpp"
#include "tools/commands.hpp"

namespace labelpose::tools {

namespace {

void usage(std::FILE* out) {
  std::fprintf(out,
               "usage: labelpose grab --config CONFIG.yaml --out DIR [--count N] "
               "[--timeout-ms MS]\n"
               "  Grabs N pairs (default 1) through the `cameras:` section of the daemon's\n"
               "  config and writes DIR/NNNN_left.png, DIR/NNNN_right.png and DIR/NNNN.json\n"
               "  (frame ids, timestamps, camera settings read back from the devices).\n");
}

std::string frame_json(const drivers::CameraFrame& f) {
  return "{\"frame_id\":" + std::to_string(f.frame_id) +
         ",\"timestamp_ns\":" + std::to_string(f.timestamp_ns) +
         ",\"width\":" + std::to_string(f.image.cols) +
         ",\"height\":" + std::to_string(f.image.rows) +
         ",\"channels\":" + std::to_string(f.image.channels()) + "}";
}

}  // namespace

int grab_command(const Args& args) {
  std::string config_path;
  std::string out_dir;
  long count = 1;
  long timeout_ms = 0;  // 0: cameras.timeout_ms (aravis) or 2000
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const bool has_value = i + 1 < args.size();
    if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else if (a == "--config" && has_value) {
      config_path = args[++i];
    } else if (a == "--out" && has_value) {
      out_dir = args[++i];
    } else if (a == "--count" && has_value) {
      count = std::strtol(args[++i].c_str(), nullptr, 10);
    } else if (a == "--timeout-ms" && has_value) {
      timeout_ms = std::strtol(args[++i].c_str(), nullptr, 10);
    } else {
      std::fprintf(stderr, "labelpose grab: unexpected argument '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
  }
  if (config_path.empty() || out_dir.empty() || count < 1 || timeout_ms < 0) {
    usage(stderr);
    return 2;
  }
  auto config = config::load_config(config_path);
  if (!config.ok()) {
    std::fprintf(stderr, "labelpose grab: %s\n", config.error().c_str());
    return 2;
  }
  const drivers::SourceOptions& cameras = config->cameras;
  if (const std::string e = cameras.validate(); !e.empty()) {
    std::fprintf(stderr, "labelpose grab: %s: %s\n", config_path.c_str(), e.c_str());
    return 2;
  }
  if (timeout_ms == 0) {
    timeout_ms = cameras.driver == "aravis" ? std::max(cameras.aravis.timeout_ms, 100) : 2000;
  }
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) {
    std::fprintf(stderr, "labelpose grab: cannot create '%s': %s\n", out_dir.c_str(),
                 ec.message().c_str());
    return 2;
  }
  auto source = drivers::make_source(cameras);
  if (const std::string e = source->open(); !e.empty()) {
    std::fprintf(stderr, "labelpose grab: %s\n", e.c_str());
    return 1;
  }
  if (const std::string e = source->start(); !e.empty()) {
    std::fprintf(stderr, "labelpose grab: %s\n", e.c_str());
    return 1;
  }
  int rc = 0;
  for (long k = 0; k < count; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    auto r = source->grab(std::chrono::milliseconds(timeout_ms));
    const double latency_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (auto* e = std::get_if<drivers::GrabError>(&r)) {
      std::fprintf(stderr, "labelpose grab: pair %ld: %s (%s)\n", k, e->message.c_str(),
                   drivers::to_string(e->code));
      rc = 1;
      break;
    }
    const auto& f = std::get<drivers::StereoFrame>(r);
    char stem[32];
    std::snprintf(stem, sizeof stem, "%04ld", k);
    const std::filesystem::path dir(out_dir);
    const auto left = dir / (std::string(stem) + "_left.png");
    const auto right = dir / (std::string(stem) + "_right.png");
    std::string why;
    if (!drivers::write_image_file(left.string(), f.left.image, why) ||
        !drivers::write_image_file(right.string(), f.right.image, why)) {
      std::fprintf(stderr, "labelpose grab: %s\n", why.c_str());
      rc = 2;
      break;
    }
    const auto json_path = dir / (std::string(stem) + ".json");
    std::FILE* js = std::fopen(json_path.c_str(), "w");
    if (js == nullptr) {
      std::fprintf(stderr, "labelpose grab: cannot write %s\n", json_path.c_str());
      rc = 2;
      break;
    }
    std::fprintf(js,
                 "{\"index\":%ld,\"sequence\":%llu,\"source\":%s,\"grab_ms\":%.2f,"
                 "\"left\":%s,\"right\":%s,\"settings\":%s}\n",
                 k, static_cast<unsigned long long>(f.sequence),
                 drivers::json_string(f.source_name).c_str(), latency_ms,
                 frame_json(f.left).c_str(), frame_json(f.right).c_str(),
                 source->settings_json().c_str());
    std::fclose(js);
    std::printf("%s  %s  (%dx%d, %.1f ms)\n", left.c_str(), right.c_str(), f.left.image.cols,
                f.left.image.rows, latency_ms);
  }
  const auto c = source->counters();
  std::printf("pairs %llu, incomplete frames %llu, unpaired frames %llu, timeouts %llu\n",
              static_cast<unsigned long long>(c.pairs),
              static_cast<unsigned long long>(c.incomplete_frames),
              static_cast<unsigned long long>(c.unpaired_frames),
              static_cast<unsigned long long>(c.timeouts));
  source->close();
  return rc;
}

}  // namespace labelpose::tools
