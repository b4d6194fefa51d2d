// SPDX-License-Identifier: Apache-2.0
// Result<T>: a value or an error message, for the hot path where exceptions are not used.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace labelpose {

/// An error with a human-readable message that names what is at fault (file, key, value).
struct Error {
  std::string message;
};

/// Either a T or an Error. Starts as whatever it was constructed from; never empty.
template <typename T>
class Result {
 public:
  Result(T value) : v_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
  Result(Error error) : v_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  [[nodiscard]] bool ok() const { return std::holds_alternative<T>(v_); }
  explicit operator bool() const { return ok(); }
  T& value() & { return std::get<T>(v_); }
  const T& value() const& { return std::get<T>(v_); }
  T&& value() && { return std::get<T>(std::move(v_)); }
  T* operator->() { return &std::get<T>(v_); }
  const T* operator->() const { return &std::get<T>(v_); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  [[nodiscard]] const std::string& error() const { return std::get<Error>(v_).message; }

 private:
  std::variant<T, Error> v_;
};

/// Success or an error message, for operations without a value.
class Status {
 public:
  Status() = default;
  static Status Ok() { return {}; }
  static Status Fail(std::string message) { return Status(std::move(message)); }
  [[nodiscard]] bool ok() const { return !message_.has_value(); }
  explicit operator bool() const { return ok(); }
  [[nodiscard]] const std::string& error() const { return *message_; }

 private:
  explicit Status(std::string message) : message_(std::move(message)) {}
  std::optional<std::string> message_;
};

}  // namespace labelpose
