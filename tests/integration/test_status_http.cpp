// SPDX-License-Identifier: Apache-2.0
// labelposed's status page end to end: every endpoint over 127.0.0.1 against the Modbus result,
// /metrics in the Prometheus text format, /healthz on camera loss, the LOCATE button, Chromium.
#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>
#include <sstream>
#include <thread>

#include "tests/integration/daemon_harness.hpp"

using namespace labelpose::itest;
using nlohmann::json;
using std::chrono::milliseconds;
using std::chrono::seconds;

namespace {

// The daemon logs "http: status page on http://ADDR:PORT/" once it listens.
int http_port_of(const DaemonProcess& daemon) {
  const std::string needle = "http: status page on http://127.0.0.1:";
  if (!daemon.wait_log(needle, seconds(30))) return 0;
  const std::string log = daemon.log();
  return std::atoi(log.c_str() + log.find(needle) + needle.size());
}

struct Http {
  explicit Http(int port) : client("127.0.0.1", port) {
    client.set_connection_timeout(5, 0);
    client.set_read_timeout(30, 0);
  }
  json get_json(const std::string& path) {
    auto res = client.Get(path.c_str());
    REQUIRE(res);
    REQUIRE(res->status == 200);
    CHECK(res->get_header_value("Content-Type") == "application/json");
    return json::parse(res->body);
  }
  httplib::Client client;
};

// /api/last once the worker has published `request_id` (it does so after the PLC's done_id).
json wait_last(Http& http, std::uint16_t request_id) {
  json last;
  for (int i = 0; i < 300; ++i) {
    last = http.get_json("/api/last");
    if (last.value("request_id", 0) == request_id) return last;
    std::this_thread::sleep_for(milliseconds(50));
  }
  FAIL("/api/last never showed request " << request_id << ": " << last.dump());
  return last;
}

std::string config_with_http(const TempDir& dir, const std::string& http_lines,
                             const std::string& cameras_extra = "") {
  return write_config(dir.path(), "labelposed.yaml", "http:\n  port: 0\n" + http_lines, "",
                      cameras_extra);
}

void check_vec(const json& j, const cv::Vec3d& registers, double tolerance) {
  REQUIRE(j.size() == 3);
  for (int i = 0; i < 3; ++i) CHECK(j[i].get<double>() == Approx(registers[i]).margin(tolerance));
}

// One sample of the text format: name{labels} value.
struct Sample {
  std::string name, labels;
  double value = 0;
};
struct Exposition {
  std::map<std::string, std::string> types;  ///< family -> counter | gauge | histogram | ...
  std::map<std::string, Sample> samples;     ///< "name{labels}" -> sample
};

Exposition parse_exposition(const std::string& text) {
  Exposition e;
  std::istringstream in(text);
  const std::regex type_line(
      R"(^# TYPE ([a-zA-Z_:][a-zA-Z0-9_:]*) (counter|gauge|histogram|summary|untyped)$)");
  const std::regex sample_line(
      R"(^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})? ([-+0-9.eE]+|NaN|[+-]Inf)( [0-9]+)?$)");
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line.rfind("# HELP ", 0) == 0) continue;
    std::smatch m;
    if (std::regex_match(line, m, type_line)) {
      e.types[m[1]] = m[2];
      continue;
    }
    INFO("line: " << line);
    REQUIRE(std::regex_match(line, m, sample_line));
    Sample s{m[1], m[2], std::strtod(m[3].str().c_str(), nullptr)};
    // Every sample belongs to a family declared before it (histograms: _bucket, _sum, _count).
    std::string family = s.name;
    for (const char* suffix : {"_bucket", "_sum", "_count"}) {
      const std::string sfx(suffix);
      if (!e.types.count(family) && family.size() > sfx.size() &&
          family.compare(family.size() - sfx.size(), sfx.size(), sfx) == 0)
        family = family.substr(0, family.size() - sfx.size());
    }
    CHECK(e.types.count(family) == 1);
    e.samples[s.name + s.labels] = s;
  }
  return e;
}

// The same text through an independent parser: Debian's python3-prometheus-client.
std::string python_parse(const std::string& text, const std::string& dir) {
  const std::string in = dir + "/metrics.txt";
  std::ofstream(in) << text;
  const std::string cmd =
      "/usr/bin/python3 -c 'import sys\n"
      "from prometheus_client.parser import text_string_to_metric_families as parse\n"
      "fams = list(parse(open(sys.argv[1]).read()))\n"
      "print(\" \".join(sorted(f.name + \":\" + f.type for f in fams)))' " +
      in + " 2>&1";
  std::string out;
  if (FILE* p = ::popen(cmd.c_str(), "r")) {
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    const int st = ::pclose(p);
    if (st != 0) out = "python failed: " + out;
  }
  return out;
}

bool has_chromium() { return ::access("/usr/bin/chromium", X_OK) == 0; }

// Headless Chromium with the flags of the issue and a fresh profile; returns its exit status.
int run_chromium(const TempDir& dir, const std::string& mode, const std::string& url,
                 const std::string& out_file) {
  static int run = 0;
  const std::string profile = dir.file("chromium-profile-" + std::to_string(++run));
  std::filesystem::create_directories(profile);
  const std::string cmd =
      "timeout 90 /usr/bin/chromium --headless --no-sandbox --disable-gpu --no-first-run "
      "--disable-background-networking --disable-component-update --disable-sync "
      "--user-data-dir=" +
      profile + " --window-size=1280,1700 --virtual-time-budget=15000 " + mode + " '" + url +
      "' > " + out_file + " 2> " + dir.file("chromium-stderr-" + std::to_string(run) + ".txt");
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

}  // namespace

TEST_CASE("status page: every endpoint, /api/last equals what the PLC read",
          "[integration][threads]") {
  TempDir dir;
  (void)write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config_with_http(dir, "")));
  const int port = http_port_of(daemon);
  INFO(daemon.log());
  REQUIRE(port > 0);
  Http http(port);

  // Before any request: a page, an empty last, no frame.
  CHECK(http.get_json("/api/last")["sequence"] == 0);
  auto none = http.client.Get("/frames/last.jpg");
  REQUIRE(none);
  CHECK(none->status == 404);

  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());
  const auto v = plc.run(kLocate, 0, 1);
  REQUIRE(v);
  REQUIRE(v->status == 0);
  REQUIRE(v->label_count >= 2);

  const json last = wait_last(http, 1);
  CHECK(last["status"] == "OK");
  CHECK(last["status_code"] == v->status);
  CHECK(last["label_count"] == v->label_count);
  CHECK(last["cycle_ms"] == v->cycle_ms);
  CHECK(last["frame_seq"] == v->frame_seq);
  CHECK(last["frame"] == "camera");
  CHECK(last["rotation"] == "kuka_abc");
  REQUIRE(last["labels"].size() == v->label_count);
  // Registers hold float32: compare to their precision.
  const json& best = last["labels"][0];
  check_vec(best["centroid_mm"], v->centroid_mm, 0.01);
  check_vec(best["x_axis"], v->x_axis, 1e-5);
  check_vec(best["z_axis"], v->z_axis, 1e-5);
  check_vec(best["rotation"], v->euler, 1e-3);
  CHECK(best["score"].get<double>() == Approx(v->score).epsilon(1e-5));
  CHECK(best["matches"] == v->matches);
  CHECK(best["size_mm"][0].get<double>() == Approx(v->long_mm).margin(0.01));
  CHECK(last["image"] == "/frames/last.jpg?seq=" + std::to_string(last["sequence"].get<int>()));
  CHECK(last["timing_ms"]["total"].get<double>() > 0);
  // The cameras' focus as the labels' outlines show it (sample pair: both fitted, alike).
  CHECK(last["edge_blur_px"]["left"].get<double>() > 0);
  CHECK(last["edge_blur_px"]["right"].get<double>() > 0);
  CHECK(last["edge_blur_px"]["matched"] == false);

  // SELECT 1 publishes the second label: the page's second row.
  const auto v1 = plc.run(kSelect, 1, 2);
  REQUIRE(v1);
  REQUIRE(v1->status == 0);
  check_vec(last["labels"][1]["centroid_mm"], v1->centroid_mm, 0.01);
  check_vec(last["labels"][1]["y_axis"], v1->y_axis, 1e-5);

  const json status = http.get_json("/api/status");
  CHECK(status["health"]["ok"] == true);
  CHECK(status["cameras"]["ok"] == true);
  CHECK(status["cameras"]["state"] == "streaming");
  CHECK(status["cameras"]["counters"]["pairs"].get<int>() >= 1);
  CHECK(status["modbus"]["port"] == daemon.port());
  CHECK(status["modbus"]["counters"]["clients"].get<int>() >= 1);
  CHECK(status["last"]["request_id"] == 1);
  CHECK(status["requests"]["OK"].get<int>() >= 1);
  CHECK(status["http"]["allow_trigger"] == false);
  CHECK(status["config"]["text"].get<std::string>().find("http:\n  port: 0") != std::string::npos);
  CHECK(status["errors"].is_array());

  auto jpg = http.client.Get("/frames/last.jpg");
  REQUIRE(jpg);
  REQUIRE(jpg->status == 200);
  CHECK(jpg->get_header_value("Content-Type") == "image/jpeg");
  CHECK(jpg->get_header_value("X-Labelpose-Request-Id") == "1");
  const std::vector<unsigned char> bytes(jpg->body.begin(), jpg->body.end());
  const cv::Mat image = cv::imdecode(bytes, cv::IMREAD_COLOR);
  REQUIRE_FALSE(image.empty());
  CHECK(image.cols > image.rows);  // left and right side by side
  CHECK(image.cols <= 1600);
  cv::Scalar mean, stddev;
  cv::meanStdDev(image, mean, stddev);
  CHECK(stddev[0] > 5);

  auto health = http.client.Get("/healthz");
  REQUIRE(health);
  CHECK(health->status == 200);
  CHECK(health->body.rfind("ok\n", 0) == 0);

  auto page = http.client.Get("/");
  REQUIRE(page);
  CHECK(page->status == 200);
  CHECK(page->get_header_value("Content-Type") == "text/html; charset=utf-8");
  CHECK(page->body.find("<title>labelposed status</title>") != std::string::npos);
  CHECK(page->body.find("id=\"trigger\"") == std::string::npos);
  CHECK(page->body.find("<!--TRIGGER-->") == std::string::npos);
  CHECK(page->body.find("http://") == std::string::npos);  // no external assets
  CHECK(page->body.find("https://") == std::string::npos);

  // Read-only: the button's endpoint is refused, and nothing else takes a write.
  auto trig = http.client.Post("/api/trigger", "", "text/plain");
  REQUIRE(trig);
  CHECK(trig->status == 403);
  for (const char* path : {"/api/status", "/", "/metrics"}) {
    auto put = http.client.Put(path, "x", "text/plain");
    REQUIRE(put);
    CHECK(put->status >= 400);
    auto del = http.client.Delete(path);
    REQUIRE(del);
    CHECK(del->status >= 400);
  }
  // The PLC's next request is untouched by all of that.
  const auto v2 = plc.run(kLocate, 0, 3);
  REQUIRE(v2);
  CHECK(v2->status == 0);
  CHECK(wait_last(http, 3)["label_count"] == v2->label_count);
}

TEST_CASE("status page: /metrics parses, has its families, counters only grow",
          "[integration][threads]") {
  TempDir dir;
  (void)write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config_with_http(dir, "")));
  const int port = http_port_of(daemon);
  REQUIRE(port > 0);
  Http http(port);
  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());

  auto scrape = [&] {
    auto res = http.client.Get("/metrics");
    REQUIRE(res);
    REQUIRE(res->status == 200);
    CHECK(res->get_header_value("Content-Type").rfind("text/plain; version=0.0.4", 0) == 0);
    return res->body;
  };
  REQUIRE(plc.run(kLocate, 0, 1));
  (void)wait_last(http, 1);
  const std::string text1 = scrape();
  REQUIRE(plc.run(kLocate, 0, 2));
  (void)wait_last(http, 2);
  const std::string text2 = scrape();

  const Exposition a = parse_exposition(text1);
  const Exposition b = parse_exposition(text2);
  const std::map<std::string, std::string> expected = {
      {"labelpose_requests_total", "counter"},
      {"labelpose_cycle_time_seconds", "histogram"},
      {"labelpose_stage_duration_seconds", "histogram"},
      {"labelpose_camera_reconnects_total", "counter"},
      {"labelpose_camera_incomplete_frames_total", "counter"},
      {"labelpose_camera_pairs_total", "counter"},
      {"labelpose_camera_up", "gauge"},
      {"labelpose_modbus_clients", "gauge"},
      {"labelpose_modbus_up", "gauge"},
      {"labelpose_uptime_seconds", "gauge"},
  };
  for (const auto& [name, type] : expected) {
    INFO(name);
    REQUIRE(b.types.count(name) == 1);
    CHECK(b.types.at(name) == type);
  }
  // Monotone: every counter and every histogram series is at least what it was.
  int compared = 0;
  for (const auto& [key, s] : a.samples) {
    std::string family = s.name;
    for (const char* suffix : {"_bucket", "_sum", "_count"}) {
      const std::string sfx(suffix);
      if (!a.types.count(family) && family.size() > sfx.size() &&
          family.compare(family.size() - sfx.size(), sfx.size(), sfx) == 0)
        family = family.substr(0, family.size() - sfx.size());
    }
    const std::string type = a.types.at(family);
    if (type != "counter" && type != "histogram") continue;
    INFO(key);
    REQUIRE(b.samples.count(key) == 1);
    CHECK(b.samples.at(key).value >= s.value);
    ++compared;
  }
  CHECK(compared > 30);
  const std::string ok = "labelpose_requests_total{status=\"OK\"}";
  CHECK(b.samples.at(ok).value == a.samples.at(ok).value + 1);
  CHECK(b.samples.at("labelpose_cycle_time_seconds_count").value ==
        a.samples.at("labelpose_cycle_time_seconds_count").value + 1);
  CHECK(b.samples.at("labelpose_stage_duration_seconds_count{stage=\"detect\"}").value >= 2);
  CHECK(b.samples.at("labelpose_camera_up").value == 1);
  CHECK(b.samples.at("labelpose_modbus_clients").value >= 1);
  CHECK(b.samples.at("labelpose_uptime_seconds").value >
        a.samples.at("labelpose_uptime_seconds").value);
  // The histogram's +Inf bucket is its count.
  CHECK(b.samples.at("labelpose_cycle_time_seconds_bucket{le=\"+Inf\"}").value ==
        b.samples.at("labelpose_cycle_time_seconds_count").value);

  const std::string families = python_parse(text2, dir.path());
  INFO(families);
  CHECK(families.find("labelpose_requests:counter") != std::string::npos);
  CHECK(families.find("labelpose_cycle_time_seconds:histogram") != std::string::npos);
  CHECK(families.find("labelpose_modbus_clients:gauge") != std::string::npos);
}

TEST_CASE("status page: /healthz is 503 while the camera is lost, 200 when it is back",
          "[integration][threads]") {
  TempDir dir;
  (void)write_scene(dir.path(), three_labels());
  const std::string flag = dir.file("camera-lost");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config_with_http(dir, "", "  lost_flag_file: " + flag + "\n")));
  const int port = http_port_of(daemon);
  REQUIRE(port > 0);
  Http http(port);

  auto health_is = [&](int code) {
    for (int i = 0; i < 200; ++i) {
      auto res = http.client.Get("/healthz");
      if (res && res->status == code) return res->body;
      std::this_thread::sleep_for(milliseconds(50));
    }
    return std::string("never ") + std::to_string(code);
  };
  CHECK(health_is(200).rfind("ok\n", 0) == 0);
  std::ofstream(flag) << "lost\n";
  // The camera thread notices on its next turn, or at the next grab: ask for one.
  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());
  (void)plc.run(kLocate, 0, 1);
  const std::string down = health_is(503);
  CHECK(down.find("cameras: down") != std::string::npos);
  CHECK(down.find("modbus: up") != std::string::npos);
  CHECK(http.get_json("/api/status")["health"]["ok"] == false);
  std::filesystem::remove(flag);
  CHECK(health_is(200).rfind("ok\n", 0) == 0);
}

TEST_CASE("status page: the LOCATE button exists only with http.allow_trigger",
          "[integration][threads]") {
  TempDir dir;
  (void)write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config_with_http(dir, "  allow_trigger: true\n")));
  const int port = http_port_of(daemon);
  REQUIRE(port > 0);
  Http http(port);

  auto page = http.client.Get("/");
  REQUIRE(page);
  CHECK(page->body.find("id=\"trigger\"") != std::string::npos);
  // Without the page's header (e.g. a form on another site) nothing runs.
  auto bare = http.client.Post("/api/trigger", "", "text/plain");
  REQUIRE(bare);
  CHECK(bare->status == 400);

  httplib::Headers headers = {{"X-Labelpose-Trigger", "1"}};
  auto res = http.client.Post("/api/trigger", headers, "", "text/plain");
  REQUIRE(res);
  INFO(res->body);
  REQUIRE(res->status == 200);
  const json reply = json::parse(res->body);
  CHECK(reply["status"] == "OK");
  const int id = reply["request_id"];
  CHECK(id > 0);
  // It went through the Modbus handshake: the PLC's registers show it as the last request.
  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());
  const PlcView view = plc.view();
  CHECK(view.done_id == id);
  CHECK(view.status == 0);
  CHECK(wait_last(http, static_cast<std::uint16_t>(id))["label_count"] == view.label_count);
  CHECK(daemon.wait_log("from the status page: OK", seconds(5)));
}

// A socket of the test's own listening on 127.0.0.1 (closed at the end), so a port is in use.
struct Listener {
  Listener() {
    fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && ::listen(fd, 1) == 0 &&
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0)
      port = ntohs(a.sin_port);
  }
  ~Listener() { ::close(fd); }
  Listener(const Listener&) = delete;
  Listener& operator=(const Listener&) = delete;
  int fd = -1;
  int port = 0;
};

// GET /api/status on `port`: the HTTP status, 0 when nothing answers (refused).
int status_code_on(int port) {
  httplib::Client client("127.0.0.1", port);
  client.set_connection_timeout(2, 0);
  client.set_read_timeout(10, 0);
  auto res = client.Get("/api/status");
  return res ? res->status : 0;
}

TEST_CASE("status page: SIGHUP applies http: a new port, a port in use, enabled: false",
          "[integration][threads]") {
  TempDir dir;
  (void)write_scene(dir.path(), three_labels());
  const std::string config = config_with_http(dir, "");
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config));
  const int old_port = http_port_of(daemon);
  REQUIRE(old_port > 0);
  REQUIRE(status_code_on(old_port) == 200);

  // http.port changed: the page moves to the new port and the old one is closed.
  const int new_port = free_tcp_port();
  REQUIRE(new_port > 0);
  REQUIRE(write_config(dir.path(), "labelposed.yaml",
                       "http:\n  port: " + std::to_string(new_port) + "\n") == config);
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(30)));
  INFO(daemon.log());
  REQUIRE(daemon.wait_log("reload: " + config + " applied", seconds(10)));
  CHECK(daemon.count_log("reload: http: status page now on http://127.0.0.1:" +
                         std::to_string(new_port) + "/") == 1);
  Http moved(new_port);
  CHECK(moved.get_json("/api/status")["http"]["port"] == new_port);
  CHECK(status_code_on(old_port) == 0);

  // A port another program holds: the reload applies, the error names http.port, and the page
  // stays where it was.
  Listener busy;
  REQUIRE(busy.port > 0);
  REQUIRE(write_config(dir.path(), "labelposed.yaml",
                       "http:\n  port: " + std::to_string(busy.port) + "\n") == config);
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(30)));
  REQUIRE(daemon.wait_log(
      "http.port: http: cannot listen on 127.0.0.1:" + std::to_string(busy.port), seconds(10)));
  CHECK(daemon.count_log("reload: " + config + " applied") == 2);
  CHECK(moved.get_json("/api/status")["http"]["port"] == new_port);
  // The PLC is served as before.
  PlcClient plc(daemon.port());
  const auto located = plc.run(kLocate, 0, 1);
  REQUIRE(located);
  CHECK(located->status == 0);

  // http.enabled: false stops the page; the daemon keeps serving the PLC.
  REQUIRE(write_config(dir.path(), "labelposed.yaml", "http:\n  enabled: false\n") == config);
  daemon.send_signal(SIGHUP);
  REQUIRE(daemon.wait_ready_again(seconds(30)));
  REQUIRE(daemon.wait_log("status page stopped (http.enabled: false)", seconds(10)));
  CHECK(status_code_on(new_port) == 0);
  const auto again = plc.run(kLocate, 0, 2);
  REQUIRE(again);
  CHECK(again->status == 0);
  daemon.send_signal(SIGTERM);
  CHECK(daemon.wait_exit(seconds(20)) == 0);
}

TEST_CASE("status page in headless Chromium: image and one table row per label",
          "[integration][threads]") {
  // CI installs chromium (tools/install-deps.sh): its absence is a failure, not a skip.
  REQUIRE(has_chromium());
  TempDir dir;
  (void)write_scene(dir.path(), three_labels());
  DaemonProcess daemon(dir.path());
  REQUIRE(daemon.start(config_with_http(dir, "")));
  const int port = http_port_of(daemon);
  REQUIRE(port > 0);
  Http http(port);
  PlcClient plc(daemon.port());
  REQUIRE(plc.connected());
  const auto v = plc.run(kLocate, 0, 7);
  REQUIRE(v);
  REQUIRE(v->status == 0);
  REQUIRE(v->label_count >= 2);
  (void)wait_last(http, 7);

  const std::string url = "http://127.0.0.1:" + std::to_string(port) + "/";
  const std::string dom_file = dir.file("dom.html");
  REQUIRE(run_chromium(dir, "--dump-dom", url, dom_file) == 0);
  std::ifstream dom_in(dom_file);
  const std::string dom((std::istreambuf_iterator<char>(dom_in)), {});
  INFO(dom.substr(0, 2000));
  CHECK(dom.find("data-ready=\"7\"") != std::string::npos);
  std::size_t rows = 0;
  for (auto at = dom.find("class=\"label-row"); at != std::string::npos;
       at = dom.find("class=\"label-row", at + 1))
    ++rows;
  CHECK(rows == v->label_count);
  CHECK(dom.find("data-labels=\"" + std::to_string(v->label_count) + "\"") != std::string::npos);

  const std::string png = dir.file("status_page.png");
  REQUIRE(run_chromium(dir, "--screenshot=" + png, url, dir.file("shot.txt")) == 0);
  const cv::Mat shot = cv::imread(png, cv::IMREAD_COLOR);
  REQUIRE_FALSE(shot.empty());
  CHECK(shot.cols == 1280);
  // Not blank: the header bar, the dark image and text make a wide spread of values.
  cv::Scalar mean, stddev;
  cv::meanStdDev(shot, mean, stddev);
  CHECK(stddev[0] > 20);
  cv::Mat gray;
  cv::cvtColor(shot, gray, cv::COLOR_BGR2GRAY);
  const double dark_fraction =
      static_cast<double>(cv::countNonZero(gray < 60)) / static_cast<double>(gray.total());
  CHECK(dark_fraction > 0.03);  // the annotated pair and the header
  CHECK(dark_fraction < 0.9);
  if (const char* keep = std::getenv("LABELPOSE_STATUS_SCREENSHOT")) {
    std::filesystem::copy_file(png, keep, std::filesystem::copy_options::overwrite_existing);
  }
}
