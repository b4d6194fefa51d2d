// SPDX-License-Identifier: Apache-2.0
// Signal handlers that only set flags; the main loop acts on them.
#pragma once

namespace labelpose::server {

/// Installs handlers for SIGTERM, SIGINT (stop) and SIGHUP (reload); SIGPIPE is ignored so a PLC
/// that drops its connection cannot kill the daemon. Main thread, once.
void install_signal_flags();
/// True once SIGTERM or SIGINT arrived.
bool stop_requested();
/// True if SIGHUP arrived since the last call (and clears it).
bool take_reload_request();

}  // namespace labelpose::server
