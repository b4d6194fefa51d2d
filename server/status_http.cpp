// SPDX-License-Identifier: Apache-2.0
// The status page's routes, its low-priority worker threads and the shared annotated JPEG.
#include "server/status_http.hpp"

#include <httplib.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>  // IMWRITE_* only; drivers/image_codecs.hpp encodes
#include <vector>

#include "drivers/image_codecs.hpp"
#include "pipeline/annotate.hpp"
#include "pipeline/rotation_conventions.hpp"
#include "protocol/plc_client.hpp"
#include "server/daemon.hpp"
#include "server/status_page.hpp"

namespace labelpose::server {

namespace {

using nlohmann::json;

// The HTTP threads yield to the camera, pipeline and Modbus threads whenever they compete.
void lower_this_thread_priority() { (void)setpriority(PRIO_PROCESS, ::gettid(), 10); }

/// httplib's TaskQueue with niced threads (httplib's own ThreadPool cannot be told).
class NicedPool final : public httplib::TaskQueue {
 public:
  explicit NicedPool(std::size_t threads) {
    for (std::size_t i = 0; i < threads; ++i) threads_.emplace_back([this] { run(); });
  }
  void enqueue(std::function<void()> fn) override {
    {
      std::lock_guard lock(mutex_);
      jobs_.push_back(std::move(fn));
    }
    wake_.notify_one();
  }
  void shutdown() override {
    {
      std::lock_guard lock(mutex_);
      shutdown_ = true;
    }
    wake_.notify_all();
    for (auto& t : threads_) t.join();
  }

 private:
  void run() {
    lower_this_thread_priority();
    for (;;) {
      std::function<void()> fn;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [&] { return shutdown_ || !jobs_.empty(); });
        if (jobs_.empty()) return;  // shut down and drained: every accepted socket is closed
        fn = std::move(jobs_.front());
        jobs_.pop_front();
      }
      fn();
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<std::function<void()>> jobs_;
  bool shutdown_ = false;
  std::vector<std::thread> threads_;
};

json vec3(const cv::Vec3d& v) { return json::array({v[0], v[1], v[2]}); }

std::string iso8601_utc(std::chrono::system_clock::time_point t) {
  const std::time_t secs = std::chrono::system_clock::to_time_t(t);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  return buf;
}

json counters_json(const drivers::SourceCounters& c) {
  return {{"pairs", c.pairs},
          {"incomplete_frames", c.incomplete_frames},
          {"timeouts", c.timeouts},
          {"reconnects", c.reconnects},
          {"unpaired_frames", c.unpaired_frames}};
}

json modbus_json(const protocol::PlcServerCounters& c) {
  return {{"clients", c.clients},
          {"accepted", c.accepted},
          {"rejected", c.rejected},
          {"requests", c.requests},
          {"malformed_frames", c.malformed_frames},
          {"refused_writes", c.refused_writes},
          {"idle_timeouts", c.idle_timeouts},
          {"commands", c.commands}};
}

json reply_json(const protocol::PlcReply& r) {
  return {{"request_id", r.done_id},      {"status", std::string(protocol::status_name(r.status))},
          {"label_count", r.label_count}, {"cycle_ms", r.cycle_ms},
          {"frame_seq", r.frame_seq},     {"centroid_mm", r.centroid_mm}};
}

// Health as /healthz and the page's badge see it: the cell works when both are up.
struct Health {
  bool camera = false;
  bool modbus = false;
  [[nodiscard]] bool ok() const { return camera && modbus; }
};

Health health_of(const Daemon& daemon) {
  Health h;
  const auto cam = daemon.camera_status();
  h.camera = cam.value && cam.value->ok;
  h.modbus = daemon.modbus_port() > 0;
  return h;
}

void no_store(httplib::Response& res) { res.set_header("Cache-Control", "no-store"); }

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) / 1e6;
}

// How the page's picture is made, and why so (both measured on the shared 2-core machine with
// bench_status_load):
// - No cv::cvtColor, cv::resize or anything else that enters OpenCV's parallel_for_: it holds
//   ONE process-wide flag while it runs, and a parallel_for_ another thread starts meanwhile
//   (the pipeline's) runs serially on its caller. An HTTP thread at nice +10 preempted inside
//   cvtColor or resize kept the pipeline on one core for as long as it waited for a CPU
//   (resize: 157 ms wall for 11 ms of CPU; annotate: 157 ms for 29 ms).
// - The gray pair is halved before it is drawn on, not after: drawing at full size and halving
//   then spent most of the HTTP threads' CPU in memset/memmove and page faults (a 7 MB canvas,
//   two 3.7 MB colour copies per result), and every large free unmaps pages, which interrupts
//   the pipeline's core too (a TLB flush).
// So: halve (2x2 mean, below), gray to BGR with cv::merge, annotate()'s drawing, libjpeg.
cv::Mat eight_bit(const cv::Mat& image) {
  if (image.depth() == CV_8U) return image;
  cv::Mat out;
  image.convertTo(out, CV_8U);
  return out;
}

cv::Mat bgr_without_parallel_for(const cv::Mat& image) {
  cv::Mat out;
  if (image.channels() == 1) {
    const cv::Mat planes[3] = {image, image, image};
    cv::merge(planes, 3, out);
  } else if (image.channels() == 4) {
    out.create(image.size(), CV_8UC3);
    const int from_to[] = {0, 0, 1, 1, 2, 2};
    cv::mixChannels(&image, 1, &out, 1, from_to, 3);
  } else {
    out = image;
  }
  return out;
}

// Half the width and height of an 8-bit image, each pixel the mean of a 2x2 block.
cv::Mat half_size(const cv::Mat& image) {
  const int cn = image.channels();
  cv::Mat out(image.rows / 2, image.cols / 2, image.type());
  for (int y = 0; y < out.rows; ++y) {
    const unsigned char* a = image.ptr<unsigned char>(2 * y);
    const unsigned char* b = image.ptr<unsigned char>(2 * y + 1);
    unsigned char* o = out.ptr<unsigned char>(y);
    for (int x = 0; x < out.cols; ++x) {
      const int i = 2 * x * cn;
      for (int c = 0; c < cn; ++c, ++o)
        *o = static_cast<unsigned char>((a[i + c] + a[i + cn + c] + b[i + c] + b[i + cn + c] + 2) /
                                        4);
    }
  }
  return out;
}

// The annotated pair as `labelpose detect --annotate` draws it, on the pair halved until side
// by side it is at most kMaxWidth wide (the page shows it smaller still).
cv::Mat page_picture(const cv::Mat& left, const cv::Mat& right, const PipelineResult& result,
                     const StereoCalibration& calibration) {
  constexpr int kMaxWidth = 1600;
  cv::Mat l = eight_bit(left), r = eight_bit(right);
  double f = 1;  // picture pixels per image pixel
  while (l.cols + r.cols > kMaxWidth && l.rows >= 2 && r.rows >= 2) {
    l = half_size(l);
    r = half_size(r);
    f *= 0.5;
  }
  PipelineResult shown = result;
  StereoCalibration calib = calibration;
  if (f != 1) {
    // The same drawing in the smaller picture: corners scaled, camera matrices scaled (the
    // distortion acts on normalised coordinates, so it stays as it is).
    for (auto& p : shown.labels) {
      for (auto& c : p.corners_left_px) c *= f;
      for (auto& c : p.corners_right_px) c *= f;
    }
    for (int row = 0; row < 2; ++row) {
      for (int col = 0; col < 3; ++col) {
        calib.M1(row, col) *= f;
        calib.M2(row, col) *= f;
      }
    }
  }
  return annotate(bgr_without_parallel_for(l), bgr_without_parallel_for(r), shown, calib);
}

}  // namespace

struct StatusHttpServer::FrameCache {
  std::uint64_t sequence = 0;  ///< Published<RequestRecord> sequence the JPEG was made from
  std::uint16_t request_id = 0;
  std::shared_ptr<const std::string> jpeg;
};

StatusHttpServer::StatusHttpServer(config::HttpOptions options, Daemon& daemon)
    : options_(std::move(options)), daemon_(daemon), frame_(std::make_unique<FrameCache>()) {}

StatusHttpServer::~StatusHttpServer() { stop(); }

Status StatusHttpServer::start() {
  if (Status st = options_.validate(); !st) return st;
  http_ = std::make_unique<httplib::Server>();
  const std::size_t threads = static_cast<std::size_t>(options_.threads);
  http_->new_task_queue = [threads] { return new NicedPool(threads); };
  // One request per connection: a worker is held only while it answers, so 20 pollers share
  // a few threads fairly, and stop() never waits for an idle keep-alive connection.
  http_->set_keep_alive_max_count(1);
  http_->set_read_timeout(2, 0);
  http_->set_write_timeout(2, 0);
  http_->set_payload_max_length(4096);  // nothing we serve takes a body
  // SO_REUSEADDR only: httplib's default adds SO_REUSEPORT, with which a second daemon (or
  // anything else) could bind the same port and take half the requests unnoticed.
  listen_fd_ = -1;
  http_->set_socket_options([this](socket_t sock) {
    const int yes = 1;
    (void)::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    listen_fd_ = sock;
  });
  install_routes();

  int port = options_.port;
  if (port == 0) {
    port = http_->bind_to_any_port(options_.listen);
    if (port <= 0) port = -1;
  } else if (!http_->bind_to_port(options_.listen, port)) {
    port = -1;
  }
  if (port < 0) {
    http_.reset();
    return Status::Fail("http: cannot listen on " + options_.listen + ":" +
                        std::to_string(options_.port) +
                        " (address in use, or not an address of this machine)");
  }
  // httplib's library was built with a listen backlog of 5: 20 pollers connecting while the
  // niced listener waits for a CPU overflowed it (dropped SYNs, retried a second later, counted
  // as failed requests). listen() again on a listening socket only widens its queue.
  if (listen_fd_ >= 0) (void)::listen(listen_fd_, 128);
  bound_port_ = port;
  stopping_ = false;
  listener_done_ = false;
  listener_ = std::thread([this] {
    lower_this_thread_priority();
    http_->listen_after_bind();
    listener_done_ = true;
  });
  return Status::Ok();
}

void StatusHttpServer::stop() {
  if (!http_) return;
  stopping_ = true;
  // httplib's stop() does nothing until listen_after_bind() has marked the server running, and
  // the niced listener thread may not have got that far on a loaded machine: a SIGTERM right
  // after the start left it blocked in accept() and the daemon never exited (seen under ASan in
  // 2 of 12 runs of "SIGTERM stops cleanly"). So wait for it to run (or to have given up), then
  // stop it once: a second stop() of a running server trips httplib's assertion on the socket.
  while (!listener_done_ && !http_->is_running()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  http_->stop();
  if (listener_.joinable()) listener_.join();
  http_.reset();
  bound_port_ = 0;
}

void StatusHttpServer::install_routes() {
  auto& s = *http_;
  const std::string page = status_page_html(options_.allow_trigger);
  s.Get("/", [page](const httplib::Request&, httplib::Response& res) {
    no_store(res);
    res.set_content(page, "text/html; charset=utf-8");
  });
  s.Get("/api/status", [this](const httplib::Request&, httplib::Response& res) {
    no_store(res);
    res.set_content(status_json(), "application/json");
  });
  s.Get("/api/last", [this](const httplib::Request&, httplib::Response& res) {
    no_store(res);
    res.set_content(last_json(), "application/json");
  });
  s.Get("/frames/last.jpg", [this](const httplib::Request&, httplib::Response& res) {
    no_store(res);
    std::uint16_t request_id = 0;
    const auto jpeg = last_jpeg(&request_id);
    if (!jpeg) {
      res.status = 404;
      res.set_content("no annotated frame yet: no request has captured a pair\n", "text/plain");
      return;
    }
    res.set_header("X-Labelpose-Request-Id", std::to_string(request_id));
    res.set_content(*jpeg, "image/jpeg");
  });
  s.Get("/healthz", [this](const httplib::Request&, httplib::Response& res) {
    no_store(res);
    const Health h = health_of(daemon_);
    res.status = h.ok() ? 200 : 503;
    res.set_content(std::string(h.ok() ? "ok" : "unhealthy") +
                        "\ncameras: " + (h.camera ? "up" : "down") +
                        "\nmodbus: " + (h.modbus ? "up" : "down") + "\n",
                    "text/plain");
  });
  s.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
    ScrapeInputs in;
    const auto cam = daemon_.camera_status();
    if (cam.value) {
      in.camera = cam.value->counters;
      in.camera_up = cam.value->ok;
    }
    in.modbus = daemon_.modbus_counters();
    in.modbus_up = daemon_.modbus_port() > 0;
    in.uptime_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - daemon_.started_at())
            .count();
    no_store(res);
    res.set_content(daemon_.metrics().scrape(in), "text/plain; version=0.0.4; charset=utf-8");
  });
  s.Post("/api/trigger", [this](const httplib::Request& req, httplib::Response& res) {
    no_store(res);
    // A plain cross-site form cannot set this header, so another page cannot press the button.
    if (req.get_header_value("X-Labelpose-Trigger") != "1" && options_.allow_trigger) {
      res.status = 400;
      res.set_content(R"({"error":"the X-Labelpose-Trigger: 1 header is required"})",
                      "application/json");
      return;
    }
    int code = 200;
    std::string body = trigger(&code);
    res.status = code;
    res.set_content(body, "application/json");
  });
}

std::string StatusHttpServer::status_json() const {
  const auto settings = daemon_.current_settings();
  const auto cam = daemon_.camera_status();
  const auto last = daemon_.latest();
  const Health h = health_of(daemon_);
  const auto now_steady = std::chrono::steady_clock::now();
  const double uptime_s = std::chrono::duration<double>(now_steady - daemon_.started_at()).count();

  json j;
  j["daemon"] = {{"version", LABELPOSE_VERSION},
                 {"pid", static_cast<int>(::getpid())},
                 {"uptime_s", uptime_s},
                 {"now", iso8601_utc(std::chrono::system_clock::now())}};
  j["health"] = {{"ok", h.ok()}, {"cameras", h.camera}, {"modbus", h.modbus}};
  json cameras = {{"driver", settings ? settings->config.cameras.driver : ""}};
  if (cam.value) {
    cameras["state"] = drivers::to_string(cam.value->state);
    cameras["ok"] = cam.value->ok;
    cameras["counters"] = counters_json(cam.value->counters);
  } else {
    cameras["state"] = "unknown";
    cameras["ok"] = false;
  }
  j["cameras"] = std::move(cameras);
  j["modbus"] = {{"listen", settings ? settings->config.modbus.listen : ""},
                 {"port", daemon_.modbus_port()},
                 {"up", h.modbus},
                 {"counters", modbus_json(daemon_.modbus_counters())}};
  json l = {{"sequence", last.sequence}};
  if (last.value) {
    const auto& r = *last.value;
    l["request_id"] = r.outcome.request_id;
    l["status"] = std::string(protocol::status_name(r.outcome.status));
    l["label_count"] = r.outcome.labels.size();
    l["cycle_ms"] = r.outcome.cycle_ms;
    l["finished"] = iso8601_utc(r.finished);
  }
  j["last"] = std::move(l);
  json requests = json::object();
  for (const auto& [name, count] : daemon_.metrics().requests_by_status()) requests[name] = count;
  j["requests"] = std::move(requests);
  j["http"] = {{"allow_trigger", options_.allow_trigger}, {"port", bound_port_.load()}};
  j["config"] = {{"path", daemon_.config_path()},
                 {"text", settings ? settings->config.source_text : ""}};
  j["errors"] = daemon_.recent_log();
  return j.dump();
}

std::string StatusHttpServer::last_json() const {
  const auto last = daemon_.latest();
  json j = {{"sequence", last.sequence}};
  if (!last.value) return j.dump();
  const auto& r = *last.value;
  const auto& out = r.outcome;
  const bool robot = r.settings && r.settings->robot_from_cam.has_value();
  const RotationConvention convention =
      r.settings ? r.settings->config.modbus.rotation : RotationConvention::kKukaABC;
  j["request_id"] = out.request_id;
  j["status"] = std::string(protocol::status_name(out.status));
  j["status_code"] = static_cast<int>(out.status);
  j["label_count"] = out.labels.size();
  j["cycle_ms"] = out.cycle_ms;
  j["frame_seq"] = out.frame_seq;
  j["recipe"] = r.recipe;
  j["message"] = r.message;
  j["frame"] = robot ? "robot" : "camera";
  j["rotation"] = to_string(convention);
  j["finished"] = iso8601_utc(r.finished);
  json labels = json::array();
  for (std::size_t i = 0; i < out.labels.size(); ++i) {
    const LabelPose& p = out.labels[i];
    cv::Matx33d R;
    for (int row = 0; row < 3; ++row) {
      R(row, 0) = p.x_axis[row];
      R(row, 1) = p.y_axis[row];
      R(row, 2) = p.z_axis[row];
    }
    labels.push_back({{"index", i},
                      {"centroid_mm", vec3(p.centroid_mm)},
                      {"x_axis", vec3(p.x_axis)},
                      {"y_axis", vec3(p.y_axis)},
                      {"z_axis", vec3(p.z_axis)},
                      {"rotation", rotation_to_convention(R, convention)},
                      {"score", p.score},
                      {"matches", p.matches},
                      {"size_mm", {p.long_side_mm, p.short_side_mm}}});
  }
  j["labels"] = std::move(labels);
  if (!r.left.empty()) {
    const auto& t = r.result.timing;
    j["timing_ms"] = {{"detect", t.detect_ms},
                      {"match", t.match_ms},
                      {"reconstruct", t.reconstruct_ms},
                      {"refine", t.refine_ms},
                      {"total", t.total_ms}};
    j["candidates"] = {{"left", r.result.left_candidates}, {"right", r.result.right_candidates}};
    j["edge_blur_px"] = {{"left", r.result.left_blur_px},
                         {"right", r.result.right_blur_px},
                         {"matched", r.result.blur_matched}};
    j["image"] = "/frames/last.jpg?seq=" + std::to_string(last.sequence);
  } else {
    j["timing_ms"] = nullptr;
    j["image"] = nullptr;
  }
  return j.dump();
}

std::shared_ptr<const std::string> StatusHttpServer::last_jpeg(std::uint16_t* request_id) {
  const auto last = daemon_.latest();
  std::lock_guard lock(frame_mutex_);
  const bool fresh = last.value && !last.value->left.empty() && last.value->settings &&
                     last.sequence != frame_->sequence;
  if (fresh) {
    const auto& r = *last.value;
    const double cpu_before_ms = thread_cpu_ms();
    std::vector<std::uint8_t> bytes;
    std::string why;
    const cv::Mat image = page_picture(r.left, r.right, r.result, r.settings->calibration);
    if (!image.empty() &&
        drivers::encode_image(".jpg", image, bytes, why, {cv::IMWRITE_JPEG_QUALITY, 80})) {
      frame_->jpeg = std::make_shared<const std::string>(bytes.begin(), bytes.end());
      frame_->sequence = last.sequence;
      frame_->request_id = r.outcome.request_id;
      spdlog::debug("http: annotated JPEG of request {}: {}x{}, {} bytes, {:.1f} ms CPU",
                    r.outcome.request_id, image.cols, image.rows, bytes.size(),
                    thread_cpu_ms() - cpu_before_ms);
    } else {
      spdlog::warn("http: JPEG encoding of request {} failed{}{}", r.outcome.request_id,
                   why.empty() ? "" : ": ", why);
    }
  }
  *request_id = frame_->request_id;
  return frame_->jpeg;
}

std::string StatusHttpServer::trigger(int* http_status) {
  if (!options_.allow_trigger) {
    *http_status = 403;
    return R"({"error":"the LOCATE button is off (http.allow_trigger: false): the robot owns the cell"})";
  }
  std::unique_lock lock(trigger_mutex_, std::try_to_lock);
  if (!lock.owns_lock()) {
    *http_status = 409;
    return R"({"error":"a LOCATE from this page is already running"})";
  }
  const auto settings = daemon_.current_settings();
  const auto& modbus = settings->config.modbus;
  std::string host = modbus.listen;
  if (host == "0.0.0.0") host = "127.0.0.1";
  if (host == "::") host = "::1";
  const int timeout_ms = settings->config.server.grab_timeout_ms + 60000;

  // The same handshake `labelpose trigger` runs: the page is one more Modbus client.
  protocol::PlcClient client;
  auto fail = [&](const std::string& why) {
    *http_status = 502;
    return json{{"error", why}}.dump();
  };
  if (Status st = client.connect(host, daemon_.modbus_port(), std::max(1, modbus.unit_id), 2000);
      !st)
    return fail(st.error());
  auto id = client.next_request_id();
  if (!id) return fail(id.error());
  // Write and wait briefly, then keep polling here so a stopping daemon is noticed.
  auto reply = client.run(protocol::Command::kLocate, 0, *id, modbus.word_order, 20, 200);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (!reply || reply->done_id != *id) {
    if (stopping_ || std::chrono::steady_clock::now() > deadline)
      return fail("no done_id for request " + std::to_string(*id));
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    reply = client.read(modbus.word_order);
    if (!reply) return fail(reply.error());
  }
  spdlog::info("http: LOCATE {} from the status page: {}", *id,
               protocol::status_name(reply->status));
  return reply_json(*reply).dump();
}

namespace {

bool same_http(const config::HttpOptions& a, const config::HttpOptions& b) {
  return a.enabled == b.enabled && a.listen == b.listen && a.port == b.port &&
         a.allow_trigger == b.allow_trigger && a.threads == b.threads;
}

// The keys whose change made the new server fail to bind.
std::string address_keys(const config::HttpOptions& before, const config::HttpOptions& now) {
  const bool listen = before.listen != now.listen, port = before.port != now.port;
  if (listen && port) return "http.listen, http.port";
  if (listen) return "http.listen";
  return "http.port";
}

}  // namespace

std::unique_ptr<StatusHttpServer> reload_status_http(std::unique_ptr<StatusHttpServer> running,
                                                     const config::HttpOptions& now,
                                                     Daemon& daemon) {
  if (running && same_http(running->options(), now)) return running;
  if (!now.enabled) {
    if (running) {
      running->stop();
      spdlog::info("reload: http: status page stopped (http.enabled: false)");
    }
    return nullptr;
  }
  const config::HttpOptions before = running ? running->options() : config::HttpOptions{};
  // The same fixed address: the old server must let go of the port before the new one binds.
  const bool same_address =
      running && before.listen == now.listen && before.port == now.port && now.port != 0;
  if (same_address) running->stop();
  auto fresh = std::make_unique<StatusHttpServer>(now, daemon);
  if (Status st = fresh->start(); !st) {
    if (!running) {
      spdlog::error("reload: {} (the status page is off; the PLC is served)", st.error());
      return nullptr;
    }
    if (same_address && !running->start()) {
      spdlog::error("reload: {} (and the old page could not listen again: it is off)", st.error());
      return nullptr;
    }
    spdlog::error("reload: {}: {} (the status page stays on http://{}:{}/)",
                  address_keys(before, now), st.error(), before.listen, running->bound_port());
    return running;
  }
  if (running && !same_address) running->stop();
  spdlog::info("reload: http: status page now on http://{}:{}/ (allow_trigger {})", now.listen,
               fresh->bound_port(), now.allow_trigger);
  return fresh;
}

}  // namespace labelpose::server
