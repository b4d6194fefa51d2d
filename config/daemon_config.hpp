// SPDX-License-Identifier: Apache-2.0
// DaemonConfig: the whole labelposed.yaml as option structs, and loading it.
#pragma once

#include <string>
#include <vector>

#include "config/daemon_options.hpp"
#include "drivers/source_factory.hpp"
#include "pipeline/pipeline_options.hpp"
#include "pipeline/result.hpp"
#include "protocol/modbus_options.hpp"

namespace labelpose::config {

/// A named pipeline preset the PLC selects with RECIPE (e.g. per product and label size).
/// YAML: an entry of `recipes:`; its `pipeline:` keys overlay the top-level `pipeline:`.
struct RecipeOptions {
  int number = 0;  ///< what the PLC writes as the RECIPE argument, 1..65535 (0 is the base)
  std::string name;
  PipelineOptions pipeline;
};

/// Everything labelposed reads from its YAML file. Each member is the top-level key of the
/// same name; see docs/configuration.md.
struct DaemonConfig {
  std::string calibration;  ///< stereo calibration file (pipeline/stereo_calibration.hpp)
  drivers::SourceOptions cameras;
  PipelineOptions pipeline;  ///< recipe 0, and the base every recipe overlays
  std::vector<RecipeOptions> recipes;
  protocol::ModbusOptions modbus;
  OutputOptions output;
  DiagnosticsOptions diagnostics;
  LogOptions log;
  ServerOptions server;
  HttpOptions http;
  /// The file's text exactly as parsed (load_config), shown read-only on the status page.
  std::string source_text;

  /// Cross-section rules: a calibration is named, recipe numbers are unique and non-zero.
  [[nodiscard]] Status validate() const;
  /// The pipeline options of recipe `number` (0 = `pipeline:`); nullptr if there is none.
  [[nodiscard]] const PipelineOptions* recipe_pipeline(int number) const;
};

/// Reads and validates a config file. The error is one line: "FILE:LINE:COL: key: what".
/// Thread context: any; no state is kept.
Result<DaemonConfig> load_config(const std::string& path);
/// The same for YAML text; `file_name` is used in messages.
Result<DaemonConfig> parse_config(const std::string& yaml_text, const std::string& file_name);

}  // namespace labelpose::config
