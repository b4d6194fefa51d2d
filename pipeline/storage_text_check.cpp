// SPDX-License-Identifier: Apache-2.0
// check_storage_text / check_storage_file.
#include "pipeline/storage_text_check.hpp"

#include <fstream>
#include <iterator>

namespace labelpose {

Status check_storage_text(std::string_view text) {
  if (const auto nul = text.find('\0'); nul != std::string_view::npos)
    return Status::Fail("contains a NUL byte at offset " + std::to_string(nul) +
                        " (not a text file)");
  // OpenCV's YAML parser takes exponential time on deeply nested flow collections (214 bytes
  // with ~140 '[' ran for minutes: fuzz_calibration); our files nest two levels at most.
  int depth = 0;
  for (const char c : text) {
    depth += (c == '[' || c == '{') - (c == ']' || c == '}');
    if (depth > 16) return Status::Fail("brackets nested deeper than 16 levels");
  }
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first != std::string_view::npos && text[first] == '<')
    return Status::Fail(
        "XML is not accepted: OpenCV 4.6's XML reader crashes on damaged files (tests/fuzz "
        "found several); write the file as YAML (labelpose calibrate does)");
  return Status::Ok();
}

Status check_storage_file(const std::string& path) {
  if (path.size() >= 3 && path.compare(path.size() - 3, 3, ".gz") == 0) return Status::Ok();
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Fail(path + ": cannot read");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (auto st = check_storage_text(text); !st) return Status::Fail(path + ": " + st.error());
  return Status::Ok();
}

}  // namespace labelpose
