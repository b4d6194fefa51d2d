// SPDX-License-Identifier: Apache-2.0
// Aravis fake GigE Vision cameras for tests: a private network namespace with two loopback
// addresses, fake-camera processes that can be killed, and in-process fakes with chosen pixels.
#pragma once

#include <arv.h>
#include <sched.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

extern char** environ;

namespace labelpose::test {

inline constexpr const char* kLeftAddress = "127.0.0.2";
inline constexpr const char* kRightAddress = "127.0.0.3";

/// Moves this thread (and every thread and process it starts later) into a fresh network
/// namespace whose loopback carries 127.0.0.2 and 127.0.0.3: each GigE fake needs its own
/// address (GVCP port 3956 is fixed), and the machine's own loopback must stay untouched. Call
/// first in a test, before Aravis starts threads. Needs root (CAP_SYS_ADMIN). "" = ok.
inline std::string enter_private_network() {
  if (::unshare(CLONE_NEWNET) != 0) {
    return std::string("unshare(CLONE_NEWNET) failed (tests with GigE fakes need root): ") +
           std::strerror(errno);
  }
  const int rc = std::system(
      "ip link set lo up && ip addr add 127.0.0.2/8 dev lo && ip addr add 127.0.0.3/8 dev lo");
  if (rc != 0) return "cannot configure loopback addresses in the test namespace";
  return "";
}

/// `arv-fake-gv-camera-0.8 -i ADDRESS -s SERIAL` as a child process, killed (SIGKILL) by kill()
/// or at destruction, so even a failing test leaves no process behind.
class FakeCameraProcess {
 public:
  /// `drop_per_mille` > 0 passes `-r N`: the fake drops N of every 1000 stream packets.
  FakeCameraProcess(std::string address, std::string serial, int drop_per_mille = 0)
      : address_(std::move(address)),
        serial_(std::move(serial)),
        drop_(std::to_string(drop_per_mille)) {}
  ~FakeCameraProcess() { kill(); }
  FakeCameraProcess(const FakeCameraProcess&) = delete;
  FakeCameraProcess& operator=(const FakeCameraProcess&) = delete;

  /// Starts the process and waits (bounded) until its GVCP port answers a discovery. "" = ok.
  std::string start() {
    kill();
    const char* argv[] = {
        "arv-fake-gv-camera-0.8",      "-i",          address_.c_str(), "-s", serial_.c_str(),
        drop_ == "0" ? nullptr : "-r", drop_.c_str(), nullptr};
    if (::posix_spawnp(&pid_, argv[0], nullptr, nullptr, const_cast<char**>(argv), environ) != 0) {
      pid_ = -1;
      return "cannot start arv-fake-gv-camera-0.8 (package aravis-tools)";
    }
    // The fake binds its sockets a few ms after start; a connect attempt tells us when.
    for (int i = 0; i < 50; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      GError* error = nullptr;
      ArvCamera* cam = arv_camera_new(address_.c_str(), &error);
      if (cam != nullptr) {
        g_object_unref(cam);
        return "";
      }
      g_clear_error(&error);
    }
    kill();
    return "fake camera at " + address_ + " did not come up";
  }

  void kill() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      ::waitpid(pid_, &status, 0);
      pid_ = -1;
    }
  }

 private:
  std::string address_;
  std::string serial_;
  std::string drop_;
  pid_t pid_ = -1;
};

/// A GigE Vision fake served from this process whose Mono8 frames carry `tag` in every pixel
/// but the first four, which hold a little-endian count of the frames it has filled (1, 2, ...):
/// a left/right pair assembled by request has the same count on both sides.
class TaggedFakeCamera {
 public:
  TaggedFakeCamera(const char* address, const char* serial, unsigned char tag) : tag_(tag) {
    gv_ = arv_gv_fake_camera_new(address, serial);
    if (gv_ != nullptr) {
      arv_fake_camera_set_fill_pattern(arv_gv_fake_camera_get_fake_camera(gv_), &fill, this);
    }
  }
  ~TaggedFakeCamera() {
    if (gv_ != nullptr) g_object_unref(gv_);
  }
  TaggedFakeCamera(const TaggedFakeCamera&) = delete;
  TaggedFakeCamera& operator=(const TaggedFakeCamera&) = delete;
  [[nodiscard]] bool running() const {
    return gv_ != nullptr && arv_gv_fake_camera_is_running(gv_);
  }

  /// Stands in for a trigger line: the fake has no input line, so with the camera configured
  /// for TriggerSource=Software the test fires the trigger from the camera's side, unseen by
  /// the driver (which in hardware mode never triggers by itself).
  /// Microseconds until the fake's next frame slot (it starts frames on a fixed time grid).
  [[nodiscard]] std::uint64_t us_to_next_slot() const {
    return arv_fake_camera_get_sleep_time_for_next_frame(arv_gv_fake_camera_get_fake_camera(gv_),
                                                         nullptr);
  }
  void pulse() {
    arv_fake_camera_write_register(arv_gv_fake_camera_get_fake_camera(gv_),
                                   ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOFTWARE, 1);
  }
  /// Frames filled so far (the count stamped into the latest one).
  [[nodiscard]] std::uint32_t filled() const { return filled_; }

 private:
  static void fill(ArvBuffer* buffer, void* data, guint32 /*exposure_us*/, guint32 /*gain*/,
                   ArvPixelFormat /*format*/) {
    auto* self = static_cast<TaggedFakeCamera*>(data);
    // With a custom pattern the buffer reports no size: it holds width * height Mono8 bytes.
    const auto n = static_cast<std::size_t>(arv_buffer_get_image_width(buffer)) *
                   static_cast<std::size_t>(arv_buffer_get_image_height(buffer));
    auto* px = static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
    if (px == nullptr || n < 4) return;
    std::memset(px, self->tag_, n);
    const std::uint32_t count = ++self->filled_;
    std::memcpy(px, &count, 4);
  }

  ArvGvFakeCamera* gv_ = nullptr;
  unsigned char tag_;
  std::atomic<std::uint32_t> filled_{0};
};

}  // namespace labelpose::test
