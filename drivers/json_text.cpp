// SPDX-License-Identifier: Apache-2.0
#include "drivers/json_text.hpp"

#include <nlohmann/json.hpp>

namespace labelpose::drivers {

std::string json_string(std::string_view s) {
  return nlohmann::json(std::string(s))
      .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace labelpose::drivers
