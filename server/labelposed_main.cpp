// SPDX-License-Identifier: Apache-2.0
// labelposed: the stereo label pose server for the robot PLC (Modbus TCP), run by systemd.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>

#include "config/daemon_config.hpp"
#include "server/daemon.hpp"
#include "server/signal_flags.hpp"

namespace {

constexpr const char* kDefaultConfig = "/etc/labelpose/labelposed.yaml";

void usage(std::FILE* out) {
  std::fprintf(out,
               "usage: labelposed [--config FILE]      run the server (default %s)\n"
               "       labelposed --check-config FILE  validate FILE and exit (0 valid, 1 not)\n",
               kDefaultConfig);
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path = kDefaultConfig;
  bool check_only = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--config" || a == "--check-config") && i + 1 < argc) {
      check_only = check_only || a == "--check-config";
      config_path = argv[++i];
    } else if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else {
      std::fprintf(stderr, "labelposed: unexpected argument '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
  }

  // One line per event on stderr; under systemd journald adds time and unit, so keep it short.
  auto logger = spdlog::stderr_color_mt("labelposed");
  logger->set_pattern(isatty(STDERR_FILENO) ? "%Y-%m-%d %H:%M:%S.%e %^%l%$ %v" : "%l %v");
  spdlog::set_default_logger(logger);
  spdlog::flush_on(spdlog::level::info);

  auto config = labelpose::config::load_config(config_path);
  if (check_only) {
    if (!config) {
      std::fprintf(stderr, "%s\n", config.error().c_str());
      return 1;
    }
    // The referenced files must load too, or the daemon would refuse to start on them.
    auto settings = labelpose::server::build_settings(*config);
    if (!settings) {
      std::fprintf(stderr, "%s: %s\n", config_path.c_str(), settings.error().c_str());
      return 1;
    }
    std::printf("%s: ok\n", config_path.c_str());
    return 0;
  }
  if (!config) {
    spdlog::critical("{}", config.error());
    return 1;
  }

  labelpose::server::install_signal_flags();
  labelpose::server::Daemon daemon;
  if (auto st = daemon.start(*config, config_path); !st) {
    spdlog::critical("start failed: {}", st.error());
    return 1;
  }
  while (!labelpose::server::stop_requested()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (labelpose::server::take_reload_request()) (void)daemon.reload(config_path);
  }
  spdlog::info("SIGTERM: stopping");
  daemon.stop();
  return 0;
}
