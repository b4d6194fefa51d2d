// SPDX-License-Identifier: Apache-2.0
// Test stand-ins for the daemon (a PlcHandler) and for a PLC (a libmodbus client), shared by the
// protocol tests.
#pragma once

#include <modbus/modbus.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <vector>

#include "protocol/plc_server.hpp"

namespace labelpose::protocol::test {

/// A server on 127.0.0.1 at an ephemeral port: tests running in parallel never collide.
inline ModbusOptions loopback_options() {
  ModbusOptions o;
  o.listen = "127.0.0.1";
  o.port = 0;
  return o;
}

/// A label with distinct, recognisable numbers: centroid (index*100+1, +2, +3), identity axes
/// except a 90 deg turn about z for odd indices.
inline LabelPose make_label(int index) {
  LabelPose p;
  p.centroid_mm = {index * 100.0 + 1, index * 100.0 + 2, 500.0 + index};
  if (index % 2 == 1) {
    p.x_axis = {0, 1, 0};
    p.y_axis = {-1, 0, 0};
  } else {
    p.x_axis = {1, 0, 0};
    p.y_axis = {0, 1, 0};
  }
  p.z_axis = p.x_axis.cross(p.y_axis);
  p.long_side_mm = 60 + index;
  p.short_side_mm = 40 + index;
  p.matches = 30 + index;
  p.score = 1.0 / (1 + index);
  return p;
}

/// Simulates the daemon. Manual mode: LOCATEs are queued for the test to answer. Auto mode: a
/// worker thread answers each LOCATE with `auto_labels` labels (0 = NO_LABEL).
class FakeDaemon : public PlcHandler {
 public:
  bool on_locate(std::uint16_t request_id) override {
    std::lock_guard lock(mutex_);
    if (refuse_locate_) return false;
    locates_.push_back(request_id);
    cv_.notify_all();
    return true;
  }
  bool on_recipe(std::uint16_t recipe_number) override {
    std::lock_guard lock(mutex_);
    return recipes_.count(recipe_number) != 0;
  }
  void on_reset() override {
    std::lock_guard lock(mutex_);
    ++resets_;
  }

  /// Waits for the next LOCATE (manual mode); nullopt after 10 s.
  std::optional<std::uint16_t> wait_locate() {
    std::unique_lock lock(mutex_);
    if (!cv_.wait_for(lock, std::chrono::seconds(10), [&] { return !locates_.empty(); }))
      return std::nullopt;
    const auto id = locates_.front();
    locates_.pop_front();
    return id;
  }

  /// Auto mode: answers every LOCATE on its own thread through `server`.
  void run_auto(PlcServer& server, int labels) {
    worker_ = std::jthread([this, &server, labels](std::stop_token stop) {
      while (!stop.stop_requested()) {
        std::unique_lock lock(mutex_);
        cv_.wait_for(lock, std::chrono::milliseconds(20), [&] { return !locates_.empty(); });
        while (!locates_.empty()) {
          const auto id = locates_.front();
          locates_.pop_front();
          lock.unlock();
          server.publish_captured(id);
          LocateOutcome o;
          o.request_id = id;
          o.status = labels > 0 ? PlcStatus::kOk : PlcStatus::kNoLabel;
          for (int i = 0; i < labels; ++i) o.labels.push_back(make_label(i));
          o.frame_seq = id + 1000u;
          o.cycle_ms = 7;
          server.publish_outcome(o);
          lock.lock();
        }
      }
    });
  }
  void stop_auto() { worker_ = {}; }

  void set_refuse_locate(bool refuse) {
    std::lock_guard lock(mutex_);
    refuse_locate_ = refuse;
  }
  void add_recipe(std::uint16_t n) {
    std::lock_guard lock(mutex_);
    recipes_.insert(n);
  }
  int resets() {
    std::lock_guard lock(mutex_);
    return resets_;
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::uint16_t> locates_;
  std::set<std::uint16_t> recipes_;
  bool refuse_locate_ = false;
  int resets_ = 0;
  std::jthread worker_;
};

/// A libmodbus TCP client connected to 127.0.0.1:port (nullptr members on failure).
class Client {
 public:
  explicit Client(int port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    if (ctx_ == nullptr) return;
    modbus_set_response_timeout(ctx_, 3, 0);
    if (modbus_connect(ctx_) != 0) {
      modbus_free(ctx_);
      ctx_ = nullptr;
    }
  }
  ~Client() {
    if (ctx_ != nullptr) {
      modbus_close(ctx_);
      modbus_free(ctx_);
    }
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  [[nodiscard]] bool connected() const { return ctx_ != nullptr; }
  modbus_t* ctx() { return ctx_; }

  /// Registers [address, address + count); empty on error (errno holds the Modbus error).
  std::vector<std::uint16_t> read(int address, int count) {
    std::vector<std::uint16_t> r(static_cast<std::size_t>(count));
    if (modbus_read_registers(ctx_, address, count, r.data()) != count) return {};
    return r;
  }
  /// One FC16 request; returns 0 or the Modbus errno (e.g. EMBXILADD).
  int write(int address, const std::vector<std::uint16_t>& values) {
    const int n =
        modbus_write_registers(ctx_, address, static_cast<int>(values.size()), values.data());
    return n == static_cast<int>(values.size()) ? 0 : errno;
  }
  int write_single(int address, std::uint16_t value) {
    return modbus_write_register(ctx_, address, value) == 1 ? 0 : errno;
  }

  /// Writes command/argument/id in one FC16 and polls done_id; the registers 100..157 of the
  /// read that showed done_id == id, or empty after 10 s.
  std::vector<std::uint16_t> run(std::uint16_t command, std::uint16_t argument, std::uint16_t id) {
    if (write(0, {command, argument, id}) != 0) return {};
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (std::chrono::steady_clock::now() < deadline) {
      auto r = read(100, 58);
      if (r.empty()) return {};
      if (r[2] == id) return r;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return {};
  }

 private:
  modbus_t* ctx_ = nullptr;
};

}  // namespace labelpose::protocol::test
