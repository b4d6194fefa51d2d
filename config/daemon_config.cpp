// SPDX-License-Identifier: Apache-2.0
// Loading labelposed.yaml: the top-level table, recipes as overlays of `pipeline:`.
#include "config/daemon_config.hpp"

#include <fstream>
#include <set>
#include <sstream>

#include "config/option_mappings.hpp"

namespace labelpose::config {

template <>
struct Mapping<RecipeOptions> {
  static const FieldTable<RecipeOptions>& fields() {
    static const FieldTable<RecipeOptions> t = {
        field("number", &RecipeOptions::number, closed(1, 65535)),
        field("name", &RecipeOptions::name),
        field("pipeline", &RecipeOptions::pipeline),
    };
    return t;
  }
};

namespace {

const FieldTable<DaemonConfig>& top_table() {
  using C = DaemonConfig;
  static const FieldTable<C> t = {
      field("calibration", &C::calibration),
      field("cameras", &C::cameras),
      field("pipeline", &C::pipeline),
      // Read separately after `pipeline:` (see decode_config); listed so it is a known key.
      custom_field<C>("recipes", [](const Source&, const YAML::Node&, const std::string&, C&) {}),
      field("modbus", &C::modbus),
      field("output", &C::output),
      field("diagnostics", &C::diagnostics),
      field("log", &C::log),
      field("server", &C::server),
      field("http", &C::http),
  };
  return t;
}

void decode_config(const Source& src, const YAML::Node& root, DaemonConfig& out) {
  if (!root.IsMap()) detail::fail_expected(src, root, "", "a map of sections");
  read_fields(src, root, "", out, top_table());
  // Each recipe starts from the top-level pipeline, whatever the key order in the file.
  if (const YAML::Node recipes = root["recipes"]; recipes && !recipes.IsNull()) {
    if (!recipes.IsSequence()) detail::fail_expected(src, recipes, "recipes", "a list");
    std::set<int> numbers;
    for (std::size_t i = 0; i < recipes.size(); ++i) {
      const std::string key = "recipes[" + std::to_string(i) + "]";
      RecipeOptions r;
      r.pipeline = out.pipeline;
      decode_map(src, recipes[i], key, r);
      if (r.number == 0) fail(src, recipes[i], key, "number: missing (1..65535)");
      if (!numbers.insert(r.number).second)
        fail(src, recipes[i], key + ".number",
             "recipe " + std::to_string(r.number) + " is defined twice");
      out.recipes.push_back(std::move(r));
    }
  }
  validate_after_read(src, root, "", out);
}

}  // namespace

Status DaemonConfig::validate() const {
  if (calibration.empty())
    return Status::Fail("calibration: missing (the stereo calibration file)");
  return Status::Ok();
}

const PipelineOptions* DaemonConfig::recipe_pipeline(int number) const {
  if (number == 0) return &pipeline;
  for (const auto& r : recipes)
    if (r.number == number) return &r.pipeline;
  return nullptr;
}

Result<DaemonConfig> parse_config(const std::string& yaml_text, const std::string& file_name) {
  const Source src{file_name};
  try {
    const YAML::Node root = YAML::Load(yaml_text);
    DaemonConfig config;
    decode_config(src, root, config);
    return config;
  } catch (const ConfigError& e) {
    return Error{e.what()};
  } catch (const YAML::Exception& e) {
    // Syntax errors: yaml-cpp's mark is 0-based like ours.
    return Error{file_name + ":" + std::to_string(e.mark.line + 1) + ":" +
                 std::to_string(e.mark.column + 1) + ": " + e.msg};
  }
}

Result<DaemonConfig> load_config(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Error{path + ": cannot read the configuration file"};
  std::ostringstream text;
  text << in.rdbuf();
  auto config = parse_config(text.str(), path);
  if (config) config->source_text = text.str();
  return config;
}

}  // namespace labelpose::config
