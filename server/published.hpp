// SPDX-License-Identifier: Apache-2.0
// Published<T>: a single latest value with a sequence number, written by one thread, read by any.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <utility>

namespace labelpose::server {

/// Readers get an immutable snapshot (shared_ptr to const) and the sequence it was published
/// under, so they can tell a new result from one they have seen without copying it.
/// Thread context: publish() from the owning thread, latest() from any thread.
template <typename T>
class Published {
 public:
  struct Snapshot {
    std::uint64_t sequence = 0;  ///< 0 = nothing published yet
    std::shared_ptr<const T> value;
  };

  void publish(T value) {
    auto p = std::make_shared<const T>(std::move(value));
    std::lock_guard lock(mutex_);
    latest_.value = std::move(p);
    ++latest_.sequence;
  }

  [[nodiscard]] Snapshot latest() const {
    std::lock_guard lock(mutex_);
    return latest_;
  }

 private:
  mutable std::mutex mutex_;
  Snapshot latest_;
};

}  // namespace labelpose::server
