// SPDX-License-Identifier: Apache-2.0
// A pipeline-only YAML file (for `labelpose detect --config` and the benchmarks): either a file
// with a `pipeline:` section or a file that is only that section's content.
#pragma once

#include <string>

#include "pipeline/pipeline_options.hpp"
#include "pipeline/result.hpp"

namespace labelpose::config {

/// `base` with the file's keys applied, through the daemon's field tables (same keys, same
/// file:line:column messages). Unknown keys are errors.
Result<PipelineOptions> load_pipeline_file(const std::string& path, PipelineOptions base);

}  // namespace labelpose::config
