// SPDX-License-Identifier: Apache-2.0
// A check of OpenCV FileStorage text before OpenCV 4.6's parser sees it.
#pragma once

#include <string>
#include <string_view>

#include "pipeline/result.hpp"

namespace labelpose {

/// Refuses text that crashes or hangs Debian's OpenCV 4.6 FileStorage parser (found by
/// tests/fuzz/fuzz_calibration): its XML reader dereferences null pointers on damaged files (an
/// attribute's '=' at the end of a truncated file, stray NULs or control bytes), so XML is not
/// accepted at all; NUL bytes are refused (our files are text); flow brackets may nest 16 deep
/// (its YAML parser takes exponential time on deeper nesting).
Status check_storage_text(std::string_view text);

/// Reads `path` and applies check_storage_text, unless it is gzip-compressed (".gz"), which
/// FileStorage decompresses itself. Errors name the path.
Status check_storage_file(const std::string& path);

}  // namespace labelpose
