// SPDX-License-Identifier: Apache-2.0
// Issue 7: nothing a Modbus client sends can change the daemon's files or configuration; the
// configuration and the calibration are read, never written, by labelposed.
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>

#include "tests/integration/daemon_harness.hpp"

using namespace labelpose::itest;
using std::chrono::seconds;

namespace {

struct FileState {
  std::string bytes;
  std::filesystem::file_time_type mtime;
  bool operator==(const FileState&) const = default;
};

FileState state_of(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  FileState s{std::string(std::istreambuf_iterator<char>(in), {}),
              std::filesystem::last_write_time(path)};
  return s;
}

/// The daemon's open descriptors on `path` that allow writing ("/proc/PID/fdinfo" flags).
int writable_fds_on(pid_t pid, const std::string& path) {
  const auto target = std::filesystem::canonical(path);
  int writable = 0;
  const std::string proc = "/proc/" + std::to_string(pid);
  std::error_code ec;
  for (const auto& fd : std::filesystem::directory_iterator(proc + "/fd", ec)) {
    std::error_code link_ec;
    if (std::filesystem::read_symlink(fd.path(), link_ec) != target) continue;
    std::ifstream info(proc + "/fdinfo/" + fd.path().filename().string());
    for (std::string line; std::getline(info, line);) {
      if (line.rfind("flags:", 0) != 0) continue;
      const long flags = std::stol(line.substr(6), nullptr, 8);
      if ((flags & O_ACCMODE) != O_RDONLY) ++writable;
    }
  }
  return writable;
}

}  // namespace

TEST_CASE("no Modbus request and no reload writes the config or the calibration",
          "[integration][threads]") {
  TempDir dir;
  write_scene(dir.path(), three_labels());
  const std::string config = write_config(
      dir.path(), "d.yaml", "recipes:\n  - {number: 2, name: two, pipeline: {method: paper}}\n");
  const std::string calib = dir.file("calib.yaml");
  const FileState config_before = state_of(config);
  const FileState calib_before = state_of(calib);

  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());

  // Every command code (the defined ones and garbage), with arguments that name recipes, labels
  // and nothing at all: the register map has no command that touches a file.
  std::mt19937 rng(7);
  std::uint16_t id = 0;
  for (std::uint16_t command = 0; command < 12; ++command) {
    for (std::uint16_t argument : {0, 1, 2, 9, 65535}) {
      ++id;
      REQUIRE(plc.run(command, argument, id, seconds(60)));
    }
  }
  for (int i = 0; i < 40; ++i) {
    ++id;
    REQUIRE(plc.run(static_cast<std::uint16_t>(rng() % 65536),
                    static_cast<std::uint16_t>(rng() % 65536), id, seconds(60)));
  }
  CHECK(writable_fds_on(daemon.pid(), config) == 0);
  CHECK(writable_fds_on(daemon.pid(), calib) == 0);

  // A reload reads both files again and must leave them as they were.
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_log("reload: " + config + " applied", seconds(60)));
  ++id;
  const auto after = plc.run(1, 0, id, seconds(60));
  REQUIRE(after);
  CHECK(after->status == 0);

  CHECK(state_of(config) == config_before);
  CHECK(state_of(calib) == calib_before);
}
