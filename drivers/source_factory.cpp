// SPDX-License-Identifier: Apache-2.0
// make_source(): the driver registry (two drivers, so a switch rather than a registration table).
#include "drivers/source_factory.hpp"

namespace labelpose::drivers {

std::string SourceOptions::validate() const {
  if (driver == "files") return files.validate();
  if (driver == "aravis") return aravis.validate();
  return "cameras.driver: expected 'aravis' or 'files', got '" + driver + "'";
}

std::unique_ptr<StereoSource> make_source(const SourceOptions& options) {
  if (options.driver == "files") return std::make_unique<FileSource>(options.files);
  if (options.driver == "aravis") return std::make_unique<AravisStereoSource>(options.aravis);
  return nullptr;
}

}  // namespace labelpose::drivers
