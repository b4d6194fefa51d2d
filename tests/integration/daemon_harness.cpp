// SPDX-License-Identifier: Apache-2.0
// The integration harness: files on disk, a child labelposed, a notify socket, a PLC client.
#include "tests/integration/daemon_harness.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>

#include "pipeline/stereo_calibration.hpp"

namespace labelpose::itest {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

TempDir::TempDir() {
  char templ[] = "/tmp/labelpose-itest-XXXXXX";
  const char* p = mkdtemp(templ);
  path_ = p ? p : "";
}

TempDir::~TempDir() {
  std::error_code ec;
  if (!path_.empty()) fs::remove_all(path_, ec);
}

std::vector<testing::LabelSpec> three_labels() {
  return {
      {{-170, -70, 780}, {0.08, 0.04, -1}, 10, 140, 90, -1},
      {{10, 80, 820}, {-0.04, 0.08, -1}, -25, 150, 100, -1},
      {{180, -50, 800}, {0.0, -0.06, -1}, 40, 130, 85, -1},
  };
}

std::vector<testing::TruthLabel> write_scene(const std::string& dir,
                                             const std::vector<testing::LabelSpec>& specs,
                                             int pairs) {
  const testing::RigGeometry rig = testing::RigGeometry::close();
  testing::SceneOptions options;
  std::vector<testing::TruthLabel> truth;
  for (int i = 0; i < pairs; ++i) {
    const testing::Scene scene =
        testing::render_scene(rig, options, specs, static_cast<std::uint64_t>(1000 + i));
    char name[16];
    std::snprintf(name, sizeof name, "%03d", i);
    const fs::path d = fs::path(dir) / "scenes" / name;
    fs::create_directories(d);
    cv::imwrite((d / "left.png").string(), scene.left);
    cv::imwrite((d / "right.png").string(), scene.right);
    if (i == 0) {
      truth = scene.labels;
      (void)save_stereo_calibration(scene.calib, dir + "/calib.yaml");
    }
  }
  return truth;
}

std::string write_config(const std::string& dir, const std::string& name, const std::string& extra,
                         const std::string& modbus_extra, const std::string& cameras_extra) {
  const std::string path = dir + "/" + name;
  std::ofstream out(path);
  out << "calibration: " << dir << "/calib.yaml\n"
      << "cameras:\n"
      << "  driver: files\n"
      << "  left:  {glob: \"" << dir << "/scenes/*/left.png\"}\n"
      << "  right: {glob: \"" << dir << "/scenes/*/right.png\"}\n"
      << cameras_extra << "modbus:\n"
      << "  listen: 127.0.0.1\n"
      << "  port: 0\n"
      << modbus_extra << "output:\n"
      << "  journal: " << dir << "/journal.jsonl\n"
      << "diagnostics:\n"
      << "  dir: " << dir << "/diag\n"
      << "  keep: 2\n"
      << "server:\n"
      << "  reconnect_interval_ms: 200\n"
      << extra;
  // The status page listens on 8080 by default: test daemons running side by side take any free
  // port instead, unless the test configures the section itself.
  if (extra.find("http:") == std::string::npos) out << "http:\n  port: 0\n";
  return path;
}

DaemonProcess::DaemonProcess(std::string work_dir) : dir_(std::move(work_dir)) {}

DaemonProcess::~DaemonProcess() {
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    int st = 0;
    ::waitpid(pid_, &st, 0);
  }
  if (notify_fd_ >= 0) ::close(notify_fd_);
}

bool DaemonProcess::start(const std::string& config_path,
                          const std::map<std::string, std::string>& env, bool wait_ready,
                          const std::vector<std::string>& wrapper) {
  notify_path_ = dir_ + "/notify.sock";
  ::unlink(notify_path_.c_str());
  notify_fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", notify_path_.c_str());
  if (::bind(notify_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) return false;

  const std::string log_path = dir_ + "/daemon.log";
  pid_ = ::fork();
  if (pid_ < 0) return false;
  if (pid_ == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    const int fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      ::dup2(fd, STDOUT_FILENO);
      ::dup2(fd, STDERR_FILENO);
    }
    ::setenv("NOTIFY_SOCKET", notify_path_.c_str(), 1);
    for (const auto& [k, v] : env) ::setenv(k.c_str(), v.c_str(), 1);
    std::vector<const char*> argv;
    for (const auto& w : wrapper) argv.push_back(w.c_str());
    argv.push_back(wrapper.empty() ? "labelposed" : LABELPOSED_PATH);
    argv.push_back("--config");
    argv.push_back(config_path.c_str());
    argv.push_back(nullptr);
    if (wrapper.empty())
      ::execv(LABELPOSED_PATH, const_cast<char* const*>(argv.data()));
    else
      ::execvp(argv[0], const_cast<char* const*>(argv.data()));
    std::_Exit(127);
  }
  if (!wait_ready) return true;
  // Pipelines are built for every recipe before READY; under sanitizers that takes a while.
  const auto ready = wait_notify("READY=1", std::chrono::seconds(120));
  return ready && read_port(*ready);
}

bool DaemonProcess::read_port(const std::string& ready) {
  const auto pos = ready.find("serving Modbus on ");
  if (pos == std::string::npos) return false;
  // ADDR:PORT, where an IPv6 ADDR has colons of its own: the port follows the last one.
  const auto end = ready.find('\n', pos);
  const auto colon = ready.rfind(':', end == std::string::npos ? std::string::npos : end);
  if (colon == std::string::npos || colon < pos) return false;
  port_ = std::atoi(ready.c_str() + colon + 1);
  return port_ > 0;
}

bool DaemonProcess::wait_ready_again(std::chrono::milliseconds timeout) {
  const auto ready = wait_notify("READY=1", timeout);
  return ready && read_port(*ready);
}

int free_tcp_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  int port = 0;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0)
    port = ntohs(a.sin_port);
  ::close(fd);
  return port;
}

std::optional<std::string> DaemonProcess::wait_notify(const std::string& needle,
                                                      std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  char buf[4096];
  while (Clock::now() < deadline) {
    pollfd p{notify_fd_, POLLIN, 0};
    ::poll(&p, 1, 50);
    const ssize_t n = ::recv(notify_fd_, buf, sizeof buf - 1, 0);
    if (n > 0) {
      const std::string msg(buf, static_cast<std::size_t>(n));
      if (msg.find(needle) != std::string::npos) return msg;
      continue;
    }
    int st = 0;
    if (pid_ > 0 && ::waitpid(pid_, &st, WNOHANG) == pid_) {
      pid_ = -1;  // exited before sending it
      return std::nullopt;
    }
  }
  return std::nullopt;
}

void DaemonProcess::send_signal(int signo) const {
  if (pid_ > 0) ::kill(pid_, signo);
}

std::optional<int> DaemonProcess::wait_exit(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (pid_ > 0) {
    int st = 0;
    if (::waitpid(pid_, &st, WNOHANG) == pid_) {
      pid_ = -1;
      return WIFEXITED(st) ? WEXITSTATUS(st) : -WTERMSIG(st);
    }
    if (Clock::now() >= deadline) {
      // A daemon that does not stop is a hang to fix: its threads' stacks say where it waits.
      std::fprintf(stderr, "labelposed (pid %d) has not exited; its log:\n%s\n",
                   static_cast<int>(pid_), log().c_str());
      const std::string gdb = "gdb -p " + std::to_string(pid_) +
                              " -batch -ex 'thread apply all bt' 2>&1 | grep -v '^\\[' >&2";
      if (std::system(gdb.c_str()) != 0) std::fprintf(stderr, "(no stacks: gdb failed)\n");
      return std::nullopt;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return std::nullopt;
}

std::string DaemonProcess::log() const {
  std::ifstream in(dir_ + "/daemon.log");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::size_t DaemonProcess::count_log(const std::string& needle) const {
  const std::string text = log();
  std::size_t n = 0;
  for (auto p = text.find(needle); p != std::string::npos; p = text.find(needle, p + 1)) ++n;
  return n;
}

bool DaemonProcess::wait_log(const std::string& needle, std::chrono::milliseconds timeout) const {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    if (log().find(needle) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

PlcView decode_view(const std::vector<std::uint16_t>& r, protocol::WordOrder order) {
  namespace reg = protocol::reg;
  PlcView v;
  if (r.size() < 58) return v;
  auto at = [&](std::uint16_t a) { return r[a - 100]; };
  auto f32 = [&](std::uint16_t a) { return double(protocol::decode_f32(&r[a - 100], order)); };
  auto v3 = [&](std::uint16_t a) { return cv::Vec3d(f32(a), f32(a + 2), f32(a + 4)); };
  v.heartbeat = at(reg::kHeartbeat);
  v.ack_id = at(reg::kAckId);
  v.done_id = at(reg::kDoneId);
  v.status = at(reg::kStatus);
  v.label_count = at(reg::kLabelCount);
  v.result_index = at(reg::kResultIndex);
  v.frame_seq = protocol::decode_u32(&r[reg::kFrameSeq - 100], order);
  v.cycle_ms = protocol::decode_u32(&r[reg::kCycleMs - 100], order);
  v.centroid_mm = v3(reg::kCentroid);
  v.x_axis = v3(reg::kXAxis);
  v.y_axis = v3(reg::kYAxis);
  v.z_axis = v3(reg::kZAxis);
  v.euler = v3(reg::kEuler);
  v.score = f32(reg::kScore);
  v.matches = at(reg::kMatches);
  v.long_mm = f32(reg::kLongSide);
  v.short_mm = f32(reg::kShortSide);
  v.captured_id = at(reg::kCapturedId);
  v.recipe = at(reg::kRecipe);
  return v;
}

PlcClient::PlcClient(int port, const char* host) {
  ctx_ = modbus_new_tcp(host, port);
  if (ctx_ == nullptr) return;
  modbus_set_response_timeout(ctx_, 2, 0);
  connected_ = modbus_connect(ctx_) == 0;
}

PlcClient::~PlcClient() {
  if (ctx_ != nullptr) {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
}

bool PlcClient::send(std::uint16_t command, std::uint16_t argument, std::uint16_t request_id) {
  const std::uint16_t words[3] = {command, argument, request_id};
  return connected_ && modbus_write_registers(ctx_, 0, 3, words) == 3;
}

std::vector<std::uint16_t> PlcClient::read(int address, int count) {
  std::vector<std::uint16_t> regs(static_cast<std::size_t>(count));
  if (!connected_ || modbus_read_registers(ctx_, address, count, regs.data()) != count) return {};
  return regs;
}

bool PlcClient::wait_done(std::uint16_t request_id, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    const auto r = read(protocol::reg::kDoneId, 1);
    if (!r.empty() && r[0] == request_id) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

PlcView PlcClient::view(protocol::WordOrder order) { return decode_view(read(100, 58), order); }

std::optional<PlcView> PlcClient::run(std::uint16_t command, std::uint16_t argument,
                                      std::uint16_t id, std::chrono::milliseconds timeout,
                                      protocol::WordOrder order) {
  if (!send(command, argument, id) || !wait_done(id, timeout)) return std::nullopt;
  return view(order);
}

std::pair<int, double> nearest_truth(const std::vector<testing::TruthLabel>& truth,
                                     const cv::Vec3d& centroid_mm) {
  int best = -1;
  double best_d = 1e18;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const double d = cv::norm(truth[i].pose.centroid_mm - centroid_mm);
    if (d < best_d) {
      best_d = d;
      best = static_cast<int>(i);
    }
  }
  return {best, best_d};
}

double angle_deg(const cv::Vec3d& a, const cv::Vec3d& b) {
  const double c = a.dot(b) / (cv::norm(a) * cv::norm(b));
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / M_PI;
}

std::vector<nlohmann::json> journal_lines(const std::string& path) {
  std::vector<nlohmann::json> lines;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) {
    auto j = nlohmann::json::parse(line, nullptr, false);
    if (!j.is_discarded()) lines.push_back(std::move(j));
  }
  return lines;
}

}  // namespace labelpose::itest
