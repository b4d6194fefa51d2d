// SPDX-License-Identifier: Apache-2.0
// StatusHttpServer: labelposed's status page, JSON API, annotated frame and Prometheus metrics.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "config/daemon_options.hpp"
#include "pipeline/result.hpp"

namespace httplib {
class Server;
}

namespace labelpose::server {

class Daemon;

/// The HTTP side of the daemon (cpp-httplib). Read-only by design: it reads the daemon's
/// published snapshots (latest request, camera status, settings, counters) and never changes
/// configuration or calibration. The only action is the LOCATE button when
/// `http.allow_trigger` is true, which goes through the Modbus handshake like any PLC.
///
///   GET /                 the page (self-contained: server/status_page.html, compiled in)
///   GET /api/status       daemon, cameras, Modbus, counters, configuration, recent errors
///   GET /api/last         the last finished request with its labels (output frame)
///   GET /frames/last.jpg  the annotated left/right pair of the last request that had one
///   GET /healthz          200 when cameras and Modbus are up, else 503 (the body says which)
///   GET /metrics          Prometheus text format 0.0.4
///   POST /api/trigger     LOCATE (403 unless http.allow_trigger)
///
/// Threads: one listener and `http.threads` workers, all at a lower CPU priority (nice +10)
/// than the camera, pipeline and Modbus threads. JSON and JPEG encoding happen on these threads
/// from immutable snapshots; the worker only publishes a pointer. The annotated JPEG is made
/// once per new result and shared by every client.
/// Thread context: start/stop from the main thread; the daemon must outlive the server.
class StatusHttpServer {
 public:
  StatusHttpServer(config::HttpOptions options, Daemon& daemon);
  ~StatusHttpServer();  ///< calls stop()
  StatusHttpServer(const StatusHttpServer&) = delete;
  StatusHttpServer& operator=(const StatusHttpServer&) = delete;

  /// Binds http.listen:http.port and starts the threads. Errors name the address.
  Status start();
  /// Stops listening and joins the threads (an open connection ends within ~1 s).
  void stop();
  /// The TCP port actually bound (useful with port 0); 0 before start().
  [[nodiscard]] int bound_port() const { return bound_port_; }
  [[nodiscard]] const config::HttpOptions& options() const { return options_; }

 private:
  struct FrameCache;
  void install_routes();
  [[nodiscard]] std::string status_json() const;
  [[nodiscard]] std::string last_json() const;
  /// The JPEG of the latest request with a frame; nullptr when there has been none.
  std::shared_ptr<const std::string> last_jpeg(std::uint16_t* request_id);
  /// LOCATE through the daemon's own Modbus port, as `labelpose trigger` does.
  [[nodiscard]] std::string trigger(int* http_status);

  config::HttpOptions options_;
  Daemon& daemon_;
  std::unique_ptr<httplib::Server> http_;
  std::thread listener_;
  std::atomic<int> bound_port_{0};
  int listen_fd_ = -1;  ///< the listening socket while start() binds it
  std::atomic<bool> stopping_{false};
  std::atomic<bool> listener_done_{false};  // listen_after_bind() has returned
  std::mutex frame_mutex_;                  ///< HTTP threads only: the JPEG cache
  std::unique_ptr<FrameCache> frame_;
  std::mutex trigger_mutex_;  ///< one LOCATE from the page at a time
};

/// SIGHUP's `http:` step (main thread): returns the server to keep running. Unchanged options
/// keep `running` as it is (a server that could not bind at start is tried again);
/// `http.enabled: false` stops it; otherwise a new server is started with `now`. When that fails
/// (the new address cannot be bound) the old one keeps serving and the error names the key.
std::unique_ptr<StatusHttpServer> reload_status_http(std::unique_ptr<StatusHttpServer> running,
                                                     const config::HttpOptions& now,
                                                     Daemon& daemon);

}  // namespace labelpose::server
