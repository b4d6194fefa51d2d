// SPDX-License-Identifier: Apache-2.0
// The config tests' error probe: what parse_config says of a labelposed.yaml text.
#pragma once

#include <string>

#include "config/daemon_config.hpp"

namespace labelpose::test {

/// parse_config's error for `text` (named labelposed.yaml), or "no error".
inline std::string config_error_of(const std::string& text) {
  auto r = config::parse_config(text, "labelposed.yaml");
  return r.ok() ? "no error" : r.error();
}

}  // namespace labelpose::test
