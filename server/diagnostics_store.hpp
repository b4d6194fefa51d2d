// SPDX-License-Identifier: Apache-2.0
// DiagnosticsStore: annotated images of recent and failed requests in a bounded directory.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "config/daemon_options.hpp"
#include "pipeline/result.hpp"

namespace labelpose::server {

/// Writes `<UTC time>_id<request>_<STATUS>.png` into `diagnostics.dir` and deletes the oldest
/// files so that at most `keep` images of OK requests and `keep_failed` of other ones remain
/// (names sort by time, across daemon restarts too). Thread context: the pipeline worker.
class DiagnosticsStore {
 public:
  /// Creates the directory; "" = disabled.
  Status configure(const config::DiagnosticsOptions& options);
  [[nodiscard]] bool enabled() const { return !options_.dir.empty(); }

  /// `failed`: the request did not end OK. Returns the file written ("" when disabled).
  Result<std::string> save(const cv::Mat& image, std::uint16_t request_id,
                           const std::string& status_name, bool failed);

 private:
  void prune(bool failed) const;
  config::DiagnosticsOptions options_;
};

}  // namespace labelpose::server
