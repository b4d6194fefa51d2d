// SPDX-License-Identifier: Apache-2.0
// The status page as served: the template with or without the LOCATE button.
#include "server/status_page.hpp"

namespace labelpose::server {

std::string status_page_html(bool allow_trigger) {
  std::string page(status_page_template());
  const std::string marker = "<!--TRIGGER-->";
  const auto at = page.find(marker);
  if (at != std::string::npos)
    page.replace(at, marker.size(),
                 allow_trigger ? R"(<button id="trigger" title="LOCATE through the Modbus )"
                                 R"(handshake, as labelpose trigger does">LOCATE</button>)"
                               : "");
  return page;
}

}  // namespace labelpose::server
