// SPDX-License-Identifier: Apache-2.0
// Bounded diagnostics directory: write one annotated image, delete the oldest beyond the limits.
#include "server/diagnostics_store.hpp"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <vector>

#include "drivers/image_codecs.hpp"

namespace labelpose::server {

namespace fs = std::filesystem;

namespace {

// OK images end in "_OK.png"; everything else is a failed request.
bool is_failed_name(const std::string& name) {
  return name.size() < 7 || name.compare(name.size() - 7, 7, "_OK.png") != 0;
}

std::string utc_stamp() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto us =
      std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count() %
      1000000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d%02d%02dT%02d%02d%02d.%06lld", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<long long>(us));
  return buf;
}

}  // namespace

Status DiagnosticsStore::configure(const config::DiagnosticsOptions& options) {
  options_ = options;
  if (options_.dir.empty()) return Status::Ok();
  std::error_code ec;
  fs::create_directories(options_.dir, ec);
  if (ec || !fs::is_directory(options_.dir, ec)) {
    const std::string dir = options_.dir;
    options_.dir.clear();
    return Status::Fail("diagnostics.dir: cannot create '" + dir + "'");
  }
  return Status::Ok();
}

Result<std::string> DiagnosticsStore::save(const cv::Mat& image, std::uint16_t request_id,
                                           const std::string& status_name, bool failed) {
  if (!enabled() || image.empty()) return std::string();
  const std::string name = utc_stamp() + "_id" + std::to_string(request_id) + "_" +
                           (failed ? status_name : std::string("OK")) + ".png";
  const std::string path = (fs::path(options_.dir) / name).string();
  // A file cut short (a full disk) is removed: it would take the space of the next image.
  std::string why;
  if (!drivers::write_image_file(path, image, why)) {
    return Error{"diagnostics: cannot write " + path + " (disk full or not writable?): " + why};
  }
  prune(failed);
  return path;
}

void DiagnosticsStore::prune(bool failed) const {
  const auto limit = static_cast<std::size_t>(failed ? options_.keep_failed : options_.keep);
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(options_.dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (entry.path().extension() != ".png") continue;
    if (is_failed_name(name) == failed) files.push_back(entry.path());
  }
  if (files.size() <= limit) return;
  std::sort(files.begin(), files.end());
  for (std::size_t i = 0; i + limit < files.size(); ++i) fs::remove(files[i], ec);
}

}  // namespace labelpose::server
