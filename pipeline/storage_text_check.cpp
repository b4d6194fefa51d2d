// SPDX-License-Identifier: Apache-2.0
// check_storage_text / check_storage_file.
#include "pipeline/storage_text_check.hpp"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <iterator>

namespace labelpose {

Status check_storage_text(std::string_view text) {
  if (const auto nul = text.find('\0'); nul != std::string_view::npos)
    return Status::Fail("contains a NUL byte at offset " + std::to_string(nul) +
                        " (not a text file)");
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first != std::string_view::npos && text[first] == '<')
    return Status::Fail(
        "XML is not accepted: OpenCV 4.6's XML reader crashes on damaged files (tests/fuzz "
        "found several); write the file as YAML (labelpose calibrate does)");
  // OpenCV's YAML parser takes exponential time on deeply nested flow collections (214 bytes
  // with ~140 '[' ran for minutes: fuzz_calibration); our files nest two levels at most. It also
  // loops for ever on some malformed lines (21 bytes: a "----x" line after the header, then two
  // plain lines: fuzz_calibration). The files it reads for us are OpenCV's own YAML, so outside
  // brackets every line must be blank, a comment, the %YAML directive, a document marker, a `- `
  // item or a `key:` (an identifier); anything else is refused with its line number before
  // OpenCV sees it. A third loop (a 538-byte file from a 10-minute run, reduced to 30 bytes):
  // `- ` items indented less than the first key (" a: d" then "- x", "- y"). OpenCV writes its
  // top-level keys first and nothing less indented after them, so no key or item may be.
  int depth = 0;
  int line_no = 0;
  std::size_t root_indent = std::string_view::npos;  // indentation of the first key or item
  int root_line = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    const std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (depth == 0) {
      const auto b = line.find_first_not_of(" \t\r");
      const std::string_view t = b == std::string_view::npos ? "" : line.substr(b);
      const auto rest_is_blank = [&](std::size_t from) {
        const auto k = t.find_first_not_of(" \t\r", from);
        return k == std::string_view::npos || t[k] == '#';
      };
      const bool marker = t.substr(0, 3) == "---" || t.substr(0, 3) == "...";
      bool ok = t.empty() || t[0] == '#' || (marker && rest_is_blank(3));
      if (!ok && t[0] == '%' && b == 0) {
        // Only the version directive OpenCV writes: %YAML:1.0 (or %YAML 1.0).
        ok = t.size() >= 9 && t.substr(0, 5) == "%YAML" && (t[5] == ':' || t[5] == ' ') &&
             std::isdigit(static_cast<unsigned char>(t[6])) && t[7] == '.' &&
             std::isdigit(static_cast<unsigned char>(t[8])) && rest_is_blank(9);
      }
      if (!ok && t[0] == '-') ok = t.size() == 1 || t[1] == ' ' || t[1] == '\t';
      if (!ok && (std::isalpha(static_cast<unsigned char>(t[0])) || t[0] == '_')) {
        std::size_t k = 1;
        while (k < t.size() && (std::isalnum(static_cast<unsigned char>(t[k])) || t[k] == '_')) ++k;
        ok = k < t.size() && t[k] == ':' &&
             (k + 1 == t.size() || t[k + 1] == ' ' || t[k + 1] == '\t' || t[k + 1] == '\r');
      }
      // A second find of the same loop: "---" or "..." anywhere else in a line (".---" after a
      // key line, 20 bytes). The markers are only ever whole lines.
      if (ok && !marker &&
          (t.find("---") != std::string_view::npos || t.find("...") != std::string_view::npos)) {
        ok = false;
      }
      if (!ok) {
        return Status::Fail("line " + std::to_string(line_no) +
                            ": expected 'key: value', a '- ' item, '---' or a comment");
      }
      const bool content = !t.empty() && t[0] != '#' && t[0] != '%' && !marker;
      if (content && root_indent == std::string_view::npos) {
        root_indent = b;
        root_line = line_no;
      }
    }
    // Inside brackets too: a matrix's continuation lines are indented under its key.
    if (const auto b = line.find_first_not_of(" \t\r");
        b != std::string_view::npos && line[b] != '#' && root_indent != std::string_view::npos &&
        b < root_indent) {
      return Status::Fail("line " + std::to_string(line_no) + ": indented less than line " +
                          std::to_string(root_line) + ", the first key");
    }
    for (const char c : line) {
      depth += (c == '[' || c == '{') - (c == ']' || c == '}');
      if (depth > 16) return Status::Fail("brackets nested deeper than 16 levels");
      // A closing bracket with none open (fuzz_calibration: "cols: }" and then lines indented
      // less than the first key, which the checks above skipped while inside brackets).
      if (depth < 0)
        return Status::Fail("line " + std::to_string(line_no) + ": '" + c + "' closes no bracket");
    }
  }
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
