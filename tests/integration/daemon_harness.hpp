// SPDX-License-Identifier: Apache-2.0
// Test harness: scenes of known truth on disk, a labelposed child process, a libmodbus PLC.
#pragma once

#include <modbus.h>
#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "protocol/register_map.hpp"
#include "tests/support/scene_renderer.hpp"

namespace labelpose::itest {

/// Command codes as a PLC writes them (the register map's contract, spelled as numbers on purpose).
inline constexpr std::uint16_t kLocate = 1, kSelect = 2, kReset = 3, kRecipe = 4;
/// A status as the number the PLC reads.
inline std::uint16_t code(protocol::PlcStatus s) { return static_cast<std::uint16_t>(s); }

/// A fresh directory under /tmp, removed with everything in it at the end of the test.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

/// Renders a scene of `specs` and writes dir/scenes/NNN/{left,right}.png (one pair per seed)
/// and dir/calib.yaml. Returns the truth of the first pair's labels (all pairs are the same
/// layout; the seeds only change the noise).
std::vector<testing::TruthLabel> write_scene(const std::string& dir,
                                             const std::vector<testing::LabelSpec>& specs,
                                             int pairs = 1);
/// Three well separated, fully visible labels at 0.8–0.9 m (RigGeometry::close()).
std::vector<testing::LabelSpec> three_labels();

/// A config for the files driver on dir/scenes, Modbus on 127.0.0.1 with an ephemeral port,
/// journal dir/journal.jsonl, diagnostics dir/diag; `extra` is appended (more sections) and
/// `modbus_extra` goes under `modbus:` (indented lines).
std::string write_config(const std::string& dir, const std::string& name,
                         const std::string& extra = "", const std::string& modbus_extra = "",
                         const std::string& cameras_extra = "");

/// labelposed as a child process, with a NOTIFY_SOCKET the test owns (so READY=1, STATUS= and
/// WATCHDOG=1 are observed as systemd would see them). Killed at destruction if still running.
class DaemonProcess {
 public:
  explicit DaemonProcess(std::string work_dir);
  ~DaemonProcess();
  DaemonProcess(const DaemonProcess&) = delete;
  DaemonProcess& operator=(const DaemonProcess&) = delete;

  /// Starts `labelposed --config FILE`; `env` is added to the environment. Waits for READY=1
  /// when `wait_ready` (false: returns right after fork). False on timeout or early exit.
  /// `wrapper` runs first and must exec its last arguments (e.g. {"unshare", "-m", "sh", "-c",
  /// "mount ... && exec \"$0\" \"$@\""}): labelposed's argv is appended to it.
  bool start(const std::string& config_path, const std::map<std::string, std::string>& env = {},
             bool wait_ready = true, const std::vector<std::string>& wrapper = {});
  /// The Modbus port from the STATUS= line sent with READY=1 (updated by wait_ready_again()).
  [[nodiscard]] int port() const { return port_; }
  /// After a SIGHUP: waits for the READY=1 that ends the reload and reads its STATUS= port.
  bool wait_ready_again(std::chrono::milliseconds timeout);
  /// Waits for a notify datagram containing `needle`; the datagram is returned.
  std::optional<std::string> wait_notify(const std::string& needle,
                                         std::chrono::milliseconds timeout);
  void send_signal(int signo) const;
  /// The exit status if the process ended within `timeout` (-signal if killed by one).
  std::optional<int> wait_exit(std::chrono::milliseconds timeout);
  /// Waits until the daemon's stderr contains `needle`.
  bool wait_log(const std::string& needle, std::chrono::milliseconds timeout) const;
  [[nodiscard]] std::string log() const;
  /// How many times `needle` occurs in the daemon's stderr so far.
  [[nodiscard]] std::size_t count_log(const std::string& needle) const;
  [[nodiscard]] pid_t pid() const { return pid_; }

 private:
  std::string dir_;
  std::string notify_path_;
  int notify_fd_ = -1;
  pid_t pid_ = -1;
  int port_ = 0;
  bool read_port(const std::string& ready_message);
};

/// A TCP port that was free a moment ago on 127.0.0.1 (bound to port 0, read, closed).
int free_tcp_port();

/// The result block as a PLC reads it (registers 100..157).
struct PlcView {
  std::uint16_t heartbeat = 0, ack_id = 0, done_id = 0, status = 0, label_count = 0,
                result_index = 0, captured_id = 0, recipe = 0, matches = 0;
  std::uint32_t frame_seq = 0, cycle_ms = 0;
  cv::Vec3d centroid_mm, x_axis, y_axis, z_axis, euler;
  double score = 0, long_mm = 0, short_mm = 0;
};
PlcView decode_view(const std::vector<std::uint16_t>& regs_from_100, protocol::WordOrder order);

/// A PLC on libmodbus's TCP client.
class PlcClient {
 public:
  explicit PlcClient(int port, const char* host = "127.0.0.1");
  ~PlcClient();
  PlcClient(const PlcClient&) = delete;
  PlcClient& operator=(const PlcClient&) = delete;
  [[nodiscard]] bool connected() const { return connected_; }

  /// FC16 to registers 0..2 (command, argument, request_id) in one request.
  bool send(std::uint16_t command, std::uint16_t argument, std::uint16_t request_id);
  /// Polls done_id until it equals `request_id`.
  bool wait_done(std::uint16_t request_id, std::chrono::milliseconds timeout);
  /// FC3; empty on error.
  std::vector<std::uint16_t> read(int address, int count);
  PlcView view(protocol::WordOrder order = protocol::WordOrder::kBig);
  /// send + wait_done + view; nullopt on timeout.
  std::optional<PlcView> run(std::uint16_t command, std::uint16_t argument, std::uint16_t id,
                             std::chrono::milliseconds timeout = std::chrono::seconds(60),
                             protocol::WordOrder order = protocol::WordOrder::kBig);

 private:
  modbus_t* ctx_ = nullptr;
  bool connected_ = false;
};

/// Index of the truth label whose centroid is nearest to `centroid_mm`, and the distance.
std::pair<int, double> nearest_truth(const std::vector<testing::TruthLabel>& truth,
                                     const cv::Vec3d& centroid_mm);
/// Angle between two directions in degrees.
double angle_deg(const cv::Vec3d& a, const cv::Vec3d& b);

/// The results journal's lines that parse as JSON (a line being written while it is read counts
/// once it is complete).
std::vector<nlohmann::json> journal_lines(const std::string& path);

/// Polls `done` every 50 ms until it holds or `timeout` has passed (for what the daemon writes
/// after publishing: journal lines, images); the last answer of `done` is returned.
template <typename F>
bool wait_for(F done, std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return done();
}

}  // namespace labelpose::itest
