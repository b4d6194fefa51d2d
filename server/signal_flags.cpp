// SPDX-License-Identifier: Apache-2.0
// Async-signal-safe handlers: each writes one lock-free atomic and nothing else.
#include "server/signal_flags.hpp"

#include <atomic>
#include <csignal>

namespace labelpose::server {

namespace {
std::atomic<bool> g_stop{false};
std::atomic<bool> g_reload{false};
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" void on_stop_signal(int /*signo*/) { g_stop.store(true); }
extern "C" void on_reload_signal(int /*signo*/) { g_reload.store(true); }

void set_handler(int signo, void (*handler)(int)) {
  struct sigaction sa {};
  sa.sa_handler = handler;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  sigaction(signo, &sa, nullptr);
}
}  // namespace

void install_signal_flags() {
  set_handler(SIGTERM, on_stop_signal);
  set_handler(SIGINT, on_stop_signal);
  set_handler(SIGHUP, on_reload_signal);
  set_handler(SIGPIPE, SIG_IGN);
  // A file size limit (LimitFSIZE=, ulimit -f) makes a journal or image write fail with EFBIG,
  // reported like a full disk, instead of killing the daemon.
  set_handler(SIGXFSZ, SIG_IGN);
}

bool stop_requested() { return g_stop.load(); }

bool take_reload_request() { return g_reload.exchange(false); }

}  // namespace labelpose::server
