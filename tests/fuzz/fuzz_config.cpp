// SPDX-License-Identifier: Apache-2.0
// Fuzz target: labelposed.yaml text through config::parse_config (yaml-cpp and our field tables).
// A config the loader accepts must be one every module accepts: the loader may refuse anything,
// but must never hand the daemon options that fail their own validate().
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "config/daemon_config.hpp"

namespace {

void require(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz_config: broken rule: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto config = labelpose::config::parse_config(text, "fuzz.yaml");
  if (!config) {
    require(config.error().starts_with("fuzz.yaml"), "an error that does not name the file");
    return 0;
  }
  require(config->validate().ok(), "accepted a config its validate() refuses");
  require(config->modbus.validate().ok(), "accepted modbus options that do not validate");
  require(config->pipeline.validate().ok(), "accepted pipeline options that do not validate");
  require(config->output.validate().ok(), "accepted output options that do not validate");
  require(config->diagnostics.validate().ok(), "accepted diagnostics options that do not validate");
  require(config->server.validate().ok(), "accepted server options that do not validate");
  for (const auto& r : config->recipes) {
    require(r.pipeline.validate().ok(), "accepted recipe pipeline options that do not validate");
    require(r.number >= 1 && r.number <= 65535, "a recipe number outside 1..65535");
    require(config->recipe_pipeline(r.number) != nullptr, "a recipe that cannot be found");
  }
  return 0;
}
