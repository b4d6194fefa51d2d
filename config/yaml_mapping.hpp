// SPDX-License-Identifier: Apache-2.0
// Maps YAML nodes onto option structs through one table of field descriptors per struct.
//
// Why a table and not a parser per key: the rule "YAML key == C++ field name, nested struct ==
// YAML map" then holds by construction, unknown keys are found in one place, and every value is
// type- and range-checked with the same message shape:
//   labelposed.yaml:12:7: pipeline.matching.max_rotation_deg: expected a number in (0, 90], got
//   "abc"
// yaml-cpp only parses; it has no schema layer, so this small one is written here.
//
// Thread context: loading runs on the main thread (start, SIGHUP). Errors are thrown as
// ConfigError here (exceptions only at config load) and turned into a Result by load_config().
#pragma once

#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "pipeline/result.hpp"

namespace labelpose::config {

/// A configuration error; what() is the full "file:line:column: key: message" line.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Where a document came from, for messages.
struct Source {
  std::string file;  ///< as the user spelled it
};

/// "file:line:column" of a node (1-based), or just "file" when yaml-cpp has no mark for it.
std::string where(const Source& src, const YAML::Node& node);
/// Throws ConfigError "file:L:C: key: message" (key omitted when empty).
[[noreturn]] void fail(const Source& src, const YAML::Node& node, const std::string& key,
                       const std::string& message);
/// The scalar text of a node for "got ..." parts of messages, quoted; "a map" / "a list" otherwise.
std::string describe(const YAML::Node& node);
/// "a.b" or "b" when the prefix is empty.
std::string join_key(const std::string& prefix, const std::string& name);

/// Numeric bounds of a field, rendered as "(0, 90]" in messages. Unset ends are open to infinity.
struct Range {
  std::optional<double> lo;
  std::optional<double> hi;
  bool lo_open = false;
  bool hi_open = false;

  [[nodiscard]] bool contains(double v) const;
  [[nodiscard]] std::string text() const;  ///< "" when unbounded
};
inline Range closed(double lo, double hi) { return {lo, hi, false, false}; }
inline Range open_closed(double lo, double hi) { return {lo, hi, true, false}; }
inline Range open(double lo, double hi) { return {lo, hi, true, true}; }
inline Range closed_open(double lo, double hi) { return {lo, hi, false, true}; }
inline Range at_least(double lo) { return {lo, std::nullopt, false, false}; }
inline Range greater_than(double lo) { return {lo, std::nullopt, true, false}; }

/// Specialize with `static const FieldTable<T>& fields();` to make T readable from a YAML map.
template <typename T>
struct Mapping;

/// Specialize with `static constexpr std::pair<E, const char*> names[] = {...};` for an enum.
template <typename E>
struct EnumNames;

template <typename T>
concept Mapped = requires {
  Mapping<T>::fields();
};

template <typename E>
concept NamedEnum = std::is_enum_v<E> && requires {
  EnumNames<E>::names;
};

/// Specialize with `static void decode(const Source&, const YAML::Node&, const std::string& key,
/// T&)` for a struct whose keys depend on each other (e.g. `cameras:` by `driver`).
template <typename T>
struct CustomDecoder;

template <typename T>
concept CustomDecoded = requires(const Source& s, const YAML::Node& n, const std::string& k, T& t) {
  CustomDecoder<T>::decode(s, n, k, t);
};

// Option structs check themselves after reading; our modules spell that as `Status validate()`,
// the drivers as `std::string validate()` ("" = valid) — both are honoured.
template <typename T>
concept Validating = requires(const T& t) {
  { t.validate() } -> std::convertible_to<Status>;
};
template <typename T>
concept StringValidating = requires(const T& t) {
  { t.validate() } -> std::convertible_to<std::string>;
};
template <typename T>
concept PrefixValidating = requires(const T& t, const std::string& prefix) {
  { t.validate(prefix) } -> std::convertible_to<std::string>;
};

template <typename T>
struct IsVector : std::false_type {};
template <typename T, typename A>
struct IsVector<std::vector<T, A>> : std::true_type {};

template <typename T>
struct IsStringMap : std::false_type {};
template <typename V, typename C, typename A>
struct IsStringMap<std::map<std::string, V, C, A>> : std::true_type {};

template <typename T>
struct IsOptional : std::false_type {};
template <typename T>
struct IsOptional<std::optional<T>> : std::true_type {};

/// One field of struct T: its YAML key and how to read a node into it.
template <typename T>
struct Field {
  std::string name;
  std::function<void(const Source&, const YAML::Node&, const std::string& key, T&)> read;
};

template <typename T>
using FieldTable = std::vector<Field<T>>;

template <typename T>
void decode(const Source& src, const YAML::Node& node, const std::string& key, T& out,
            const Range& range = {});

namespace detail {

[[noreturn]] void fail_expected(const Source& src, const YAML::Node& node, const std::string& key,
                                const std::string& expected);

/// True when a message starts with a dotted key of its own ("a.b: ..." or "a.b must ...").
inline bool names_key(const std::string& message) {
  const auto end = message.find_first_of(": ");
  const std::string first = message.substr(0, end);
  return first.find('.') != std::string::npos;
}

inline void require_scalar(const Source& src, const YAML::Node& node, const std::string& key,
                           const std::string& expected) {
  if (!node.IsScalar()) fail_expected(src, node, key, expected);
}

template <typename N>
void decode_number(const Source& src, const YAML::Node& node, const std::string& key, N& out,
                   const Range& range) {
  const bool integral = std::is_integral_v<N>;
  Range r = range;
  if constexpr (std::is_integral_v<N>) {
    // The type's own limits are part of what is expected (a port is 0..65535 before any check).
    if (!r.lo) r.lo = static_cast<double>(std::numeric_limits<N>::min());
    if (!r.hi) r.hi = static_cast<double>(std::numeric_limits<N>::max());
  }
  const std::string rt = r.text();
  const std::string expected =
      std::string(integral ? "an integer" : "a number") + (rt.empty() ? "" : " in " + rt);
  require_scalar(src, node, key, expected);
  const std::string& s = node.Scalar();
  if constexpr (std::is_integral_v<N>) {
    long long v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size() || s.empty())
      fail_expected(src, node, key, expected);
    if (!r.contains(static_cast<double>(v))) fail_expected(src, node, key, expected);
    out = static_cast<N>(v);
  } else {
    double v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size() || s.empty() || !std::isfinite(v))
      fail_expected(src, node, key, expected);
    if (!r.contains(v)) fail_expected(src, node, key, expected);
    out = static_cast<N>(v);
  }
}

template <typename E>
std::string enum_choices() {
  std::string s;
  for (const auto& [value, name] : EnumNames<E>::names) {
    (void)value;
    if (!s.empty()) s += " | ";
    s += name;
  }
  return s;
}

}  // namespace detail

/// Runs the struct's own check after its keys are read; the message is reported at the map.
template <typename T>
void validate_after_read(const Source& src, const YAML::Node& node, const std::string& key,
                         const T& out) {
  std::string message;
  if constexpr (Validating<T>) {
    const Status st = out.validate();
    if (!st.ok()) message = st.error();
  } else if constexpr (StringValidating<T>) {
    message = out.validate();
  } else if constexpr (PrefixValidating<T>) {
    message = out.validate(key);
  }
  if (message.empty()) return;
  // Most modules' messages already start with the full key ("pipeline.matching.ratio: ...");
  // prefixing ours again would say it twice.
  fail(src, node, detail::names_key(message) ? "" : key, message);
}

template <typename T>
std::string key_list(const FieldTable<T>& table) {
  std::string s;
  for (const auto& f : table) {
    if (!s.empty()) s += ", ";
    s += f.name;
  }
  return s;
}

/// Reads the keys present in `node` (a map, or null = keep everything) onto `out` through
/// `table`; keys that are absent keep the value `out` already has, so defaults and recipe
/// overlays both work. Unknown keys are errors. Does not validate.
template <typename T>
void read_fields(const Source& src, const YAML::Node& node, const std::string& key, T& out,
                 const FieldTable<T>& table) {
  if (node.IsNull()) return;
  if (!node.IsMap()) detail::fail_expected(src, node, key, "a map");
  for (auto it = node.begin(); it != node.end(); ++it) {
    // A copy, not a reference: the iterator's operator-> returns a temporary proxy, so a
    // reference to its .first dangles after this line (ASan: stack-use-after-scope).
    const YAML::Node k = it->first;
    const std::string name = k.IsScalar() ? k.Scalar() : std::string("?");
    const Field<T>* found = nullptr;
    for (const auto& f : table)
      if (f.name == name) found = &f;
    if (found == nullptr)
      fail(src, k, join_key(key, name), "unknown key (known: " + key_list(table) + ")");
    found->read(src, it->second, join_key(key, name), out);
  }
}

/// read_fields with the struct's own table, then its validate().
template <Mapped T>
void decode_map(const Source& src, const YAML::Node& node, const std::string& key, T& out) {
  read_fields(src, node, key, out, Mapping<T>::fields());
  validate_after_read(src, node, key, out);
}

template <typename T>
void decode(const Source& src, const YAML::Node& node, const std::string& key, T& out,
            const Range& range) {
  if constexpr (CustomDecoded<T>) {
    (void)range;
    CustomDecoder<T>::decode(src, node, key, out);
  } else if constexpr (std::is_same_v<T, bool>) {
    (void)range;
    detail::require_scalar(src, node, key, "true or false");
    const std::string& s = node.Scalar();
    if (s == "true")
      out = true;
    else if (s == "false")
      out = false;
    else
      detail::fail_expected(src, node, key, "true or false");
  } else if constexpr (std::is_same_v<T, std::string>) {
    (void)range;
    detail::require_scalar(src, node, key, "a string");
    out = node.Scalar();
  } else if constexpr (NamedEnum<T>) {
    (void)range;
    const std::string expected = "one of " + detail::enum_choices<T>();
    detail::require_scalar(src, node, key, expected);
    for (const auto& [value, name] : EnumNames<T>::names) {
      if (node.Scalar() == name) {
        out = value;
        return;
      }
    }
    detail::fail_expected(src, node, key, expected);
  } else if constexpr (std::is_arithmetic_v<T>) {
    detail::decode_number(src, node, key, out, range);
  } else if constexpr (IsVector<T>::value) {
    if (node.IsNull()) {
      out.clear();
      return;
    }
    if (!node.IsSequence()) detail::fail_expected(src, node, key, "a list");
    T values;
    for (std::size_t i = 0; i < node.size(); ++i) {
      typename T::value_type v{};
      decode(src, node[i], key + "[" + std::to_string(i) + "]", v, range);
      values.push_back(std::move(v));
    }
    out = std::move(values);
  } else if constexpr (IsStringMap<T>::value) {
    if (node.IsNull()) {
      out.clear();
      return;
    }
    if (!node.IsMap()) detail::fail_expected(src, node, key, "a map");
    T values;
    for (auto it = node.begin(); it != node.end(); ++it) {
      const std::string name = it->first.IsScalar() ? it->first.Scalar() : std::string("?");
      typename T::mapped_type v{};
      decode(src, it->second, join_key(key, name), v, range);
      values[name] = std::move(v);
    }
    out = std::move(values);
  } else if constexpr (IsOptional<T>::value) {
    if (node.IsNull()) {
      out.reset();
      return;
    }
    typename T::value_type v = out.value_or(typename T::value_type{});
    decode(src, node, key, v, range);
    out = std::move(v);
  } else if constexpr (Mapped<T>) {
    (void)range;
    decode_map(src, node, key, out);
  } else {
    static_assert(sizeof(T) == 0, "no YAML mapping for this field type");
  }
}

/// A descriptor for `T::*member` under YAML key `name`, with optional numeric bounds.
template <typename T, typename M>
Field<T> field(std::string name, M T::*member, Range range = {}) {
  return Field<T>{std::move(name),
                  [member, range](const Source& src, const YAML::Node& node, const std::string& key,
                                  T& out) { decode(src, node, key, out.*member, range); }};
}

/// A descriptor with a hand-written reader, for the few keys that are not one member.
template <typename T>
Field<T> custom_field(
    std::string name,
    std::function<void(const Source&, const YAML::Node&, const std::string&, T&)> read) {
  return Field<T>{std::move(name), std::move(read)};
}

/// The YAML spelling of an enum value (for docs, logs and round trips).
template <NamedEnum E>
const char* enum_name(E value) {
  for (const auto& [v, name] : EnumNames<E>::names)
    if (v == value) return name;
  return "?";
}

}  // namespace labelpose::config
