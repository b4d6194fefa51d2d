// SPDX-License-Identifier: Apache-2.0
// JSON string literals for the drivers' settings records (and the grab command's metadata).
#pragma once

#include <string>
#include <string_view>

namespace labelpose::drivers {

// `s` as a JSON string literal, quotes included. Escaping is nlohmann-json's; bytes that are not
// UTF-8 (a camera reports whatever its firmware holds) become U+FFFD instead of an exception.
std::string json_string(std::string_view s);

}  // namespace labelpose::drivers
