// SPDX-License-Identifier: Apache-2.0
// The status page: server/status_page.html, compiled into the daemon.
#pragma once

#include <string>
#include <string_view>

namespace labelpose::server {

/// server/status_page.html as it was when CMake last ran (it re-runs when the file changes).
std::string_view status_page_template();
/// The page as served: the LOCATE button is in it only when `allow_trigger`.
std::string status_page_html(bool allow_trigger);

}  // namespace labelpose::server
