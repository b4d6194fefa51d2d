// SPDX-License-Identifier: Apache-2.0
// A check of OpenCV FileStorage text before OpenCV 4.6's parser sees it.
#pragma once

#include <string>
#include <string_view>

#include "pipeline/result.hpp"

namespace labelpose {

/// Refuses text that crashes Debian's OpenCV 4.6 FileStorage parser (found by
/// tests/fuzz/fuzz_calibration): its XML parser reads through a null pointer when an attribute's
/// `=` is followed by the end of the text or by a NUL byte, which a truncated or corrupted
/// calibration file can do. Our files are text, so any NUL byte is refused, and XML text must
/// end with `>`. Flow brackets may nest 16 deep (its YAML parser takes exponential time on deeper
/// nesting). Errors: "brackets nested deeper than 16 levels", "contains a NUL byte at offset N",
/// "XML ends without '>' (truncated?)".
Status check_storage_text(std::string_view text);

/// Reads `path` and applies check_storage_text, unless it is gzip-compressed (".gz"), which
/// FileStorage decompresses itself. Errors name the path.
Status check_storage_file(const std::string& path);

}  // namespace labelpose
