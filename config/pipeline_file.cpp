// SPDX-License-Identifier: Apache-2.0
#include "config/pipeline_file.hpp"

#include <yaml-cpp/yaml.h>

#include <filesystem>

#include "config/option_mappings.hpp"
#include "config/yaml_mapping.hpp"

namespace labelpose::config {

Result<PipelineOptions> load_pipeline_file(const std::string& path, PipelineOptions base) {
  if (!std::filesystem::is_regular_file(path)) return Error{path + ": no such file"};
  try {
    const YAML::Node root = YAML::LoadFile(path);
    const Source src{path};
    YAML::Node section = root;
    if (root.IsMap()) {
      const std::string key = "pipeline";
      if (const YAML::Node p = root[key]; p.IsDefined()) section = p;
    }
    if (!section.IsNull()) decode(src, section, "pipeline", base);
  } catch (const ConfigError& e) {
    return Error{e.what()};
  } catch (const YAML::Exception& e) {
    return Error{path + ": " + e.what()};
  }
  if (auto st = base.validate(); !st) return Error{path + ": " + st.error()};
  return base;
}

}  // namespace labelpose::config
