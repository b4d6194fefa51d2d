// SPDX-License-Identifier: Apache-2.0
// Picks the StereoSource implementation named by the configuration (`cameras.driver`).
#pragma once

#include <memory>
#include <string>

#include "drivers/aravis_source.hpp"
#include "drivers/file_source.hpp"
#include "drivers/stereo_source.hpp"

namespace labelpose::drivers {

/// YAML: the `cameras:` map. `driver` selects which of the two option structs is used; the
/// config module maps `cameras.left/right` onto files.left/right or aravis.left/right by driver.
struct SourceOptions {
  std::string driver = "files";  ///< files | aravis
  FileSourceOptions files;
  AravisStereoOptions aravis;
  /// "" when valid, else a message naming the offending key under `cameras.`.
  [[nodiscard]] std::string validate() const;
};

/// The source for `options.driver`, not yet opened; nullptr if the driver name is unknown
/// (validate() reports that).
std::unique_ptr<StereoSource> make_source(const SourceOptions& options);

}  // namespace labelpose::drivers
