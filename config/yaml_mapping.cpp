// SPDX-License-Identifier: Apache-2.0
// Message formatting and numeric bounds for the YAML field mapping.
#include "config/yaml_mapping.hpp"

#include <iomanip>

namespace labelpose::config {

std::string where(const Source& src, const YAML::Node& node) {
  const YAML::Mark m = node.Mark();
  if (m.is_null() || m.line < 0) return src.file;
  return src.file + ":" + std::to_string(m.line + 1) + ":" + std::to_string(m.column + 1);
}

void fail(const Source& src, const YAML::Node& node, const std::string& key,
          const std::string& message) {
  throw ConfigError(where(src, node) + ": " + (key.empty() ? "" : key + ": ") + message);
}

std::string describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing";
  if (node.IsMap()) return "a map";
  if (node.IsSequence()) return "a list";
  std::ostringstream out;
  out << std::quoted(node.Scalar());
  return out.str();
}

std::string join_key(const std::string& prefix, const std::string& name) {
  return prefix.empty() ? name : prefix + "." + name;
}

namespace {
std::string number_text(double v) {
  if (v == std::numeric_limits<double>::infinity()) return "inf";
  std::ostringstream out;
  out << std::setprecision(15) << v;
  return out.str();
}
}  // namespace

bool Range::contains(double v) const {
  if (lo && (lo_open ? v <= *lo : v < *lo)) return false;
  if (hi && (hi_open ? v >= *hi : v > *hi)) return false;
  return true;
}

std::string Range::text() const {
  if (!lo && !hi) return "";
  if (lo && !hi) return std::string(lo_open ? "(" : "[") + number_text(*lo) + ", inf)";
  if (!lo && hi) return "(-inf, " + number_text(*hi) + (hi_open ? ")" : "]");
  return std::string(lo_open ? "(" : "[") + number_text(*lo) + ", " + number_text(*hi) +
         (hi_open ? ")" : "]");
}

namespace detail {
void fail_expected(const Source& src, const YAML::Node& node, const std::string& key,
                   const std::string& expected) {
  fail(src, node, key, "expected " + expected + ", got " + describe(node));
}
}  // namespace detail

}  // namespace labelpose::config
