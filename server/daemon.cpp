// SPDX-License-Identifier: Apache-2.0
// The daemon's threads: capture on request, run the pipeline, publish, log, journal, diagnose.
#include "server/daemon.hpp"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <map>
#include <nlohmann/json.hpp>

#include "drivers/source_factory.hpp"
#include "pipeline/annotate.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/result_json.hpp"
#include "server/diagnostics_store.hpp"
#include "server/results_journal.hpp"
#include "server/status_http.hpp"

namespace labelpose::server {

using protocol::PlcStatus;
using Clock = std::chrono::steady_clock;

namespace {

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
      .count();
}

// The YAML text of one section, to tell on reload whether a restart-only section changed.
std::string section_fingerprint(const std::string& path, const char* section) {
  try {
    return YAML::Dump(YAML::LoadFile(path)[section]);
  } catch (const YAML::Exception&) {
    return "";
  }
}

std::string utc_iso8601() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03lldZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<long long>(ms));
  return buf;
}

// Poses are computed in the left camera frame; the robot wants its base frame.
LabelPose to_robot_frame(const LabelPose& in_cam, const RigidTransform& robot_from_cam) {
  LabelPose p = in_cam;
  p.centroid_mm = robot_from_cam.apply(in_cam.centroid_mm);
  p.x_axis = robot_from_cam.rotate(in_cam.x_axis);
  p.y_axis = robot_from_cam.rotate(in_cam.y_axis);
  p.z_axis = robot_from_cam.rotate(in_cam.z_axis);
  for (std::size_t i = 0; i < p.corners_mm.size(); ++i)
    p.corners_mm[i] = robot_from_cam.apply(in_cam.corners_mm[i]);
  return p;
}

nlohmann::json vec_json(const cv::Vec3d& v) { return nlohmann::json::array({v[0], v[1], v[2]}); }

spdlog::level::level_enum spd_level(config::LogLevel level) {
  switch (level) {
    case config::LogLevel::kTrace:
      return spdlog::level::trace;
    case config::LogLevel::kDebug:
      return spdlog::level::debug;
    case config::LogLevel::kInfo:
      return spdlog::level::info;
    case config::LogLevel::kWarn:
      return spdlog::level::warn;
    case config::LogLevel::kError:
      return spdlog::level::err;
  }
  return spdlog::level::info;
}

}  // namespace

Result<std::shared_ptr<const DaemonSettings>> build_settings(const config::DaemonConfig& config) {
  auto s = std::make_shared<DaemonSettings>();
  s->config = config;
  auto calib = load_stereo_calibration(config.calibration);
  if (!calib) return Error{"calibration: " + calib.error()};
  s->calibration = std::move(*calib);
  if (config.output.frame == config::OutputFrame::kRobot) {
    auto t = load_robot_from_cam(config.output.robot_from_cam);
    if (!t) return Error{"output.robot_from_cam: " + t.error()};
    s->robot_from_cam = *t;
  }
  // Every recipe must make a pipeline with this calibration, or the PLC would find out later.
  if (auto p = Pipeline::create(s->calibration, config.pipeline); !p)
    return Error{"pipeline: " + p.error()};
  for (const auto& r : config.recipes) {
    if (auto p = Pipeline::create(s->calibration, r.pipeline); !p)
      return Error{"recipe " + std::to_string(r.number) + " (" + r.name + "): " + p.error()};
  }
  return std::shared_ptr<const DaemonSettings>(std::move(s));
}

Daemon::Daemon() = default;

Daemon::~Daemon() { stop(); }

std::shared_ptr<const DaemonSettings> Daemon::settings() const {
  std::lock_guard lock(settings_mutex_);
  return settings_;
}

int Daemon::modbus_port() const { return plc_ ? plc_->bound_port() : 0; }

protocol::PlcServerCounters Daemon::modbus_counters() const {
  return plc_ ? plc_->counters() : protocol::PlcServerCounters{};
}

std::vector<std::string> Daemon::recent_log() const {
  return recent_log_ ? recent_log_->last_formatted() : std::vector<std::string>{};
}

Status Daemon::start(const config::DaemonConfig& config, const std::string& config_path) {
  spdlog::set_level(spd_level(config.log.level));
  config_path_ = config_path;
  started_at_ = Clock::now();
  if (!recent_log_) {
    // The status page's "last errors": before any thread of ours logs, so the sink list is
    // changed while nobody else uses it.
    recent_log_ = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(50);
    recent_log_->set_level(spdlog::level::warn);
    recent_log_->set_pattern("%Y-%m-%d %H:%M:%S.%e %l %v");
    spdlog::default_logger()->sinks().push_back(recent_log_);
  }
  auto built = build_settings(config);
  if (!built) return Status::Fail(built.error());
  {
    std::lock_guard lock(settings_mutex_);
    settings_ = *built;
  }
  modbus_fingerprint_ = section_fingerprint(config_path, "modbus");
  cameras_fingerprint_ = section_fingerprint(config_path, "cameras");
  spdlog::info("calibration {} loaded (baseline {:.1f} mm)", config.calibration,
               settings_->calibration.baseline_mm());

  auto source = drivers::make_source(config.cameras);
  if (!source)
    return Status::Fail("cameras.driver: no driver named '" + config.cameras.driver + "'");
  bool camera_ok = false;
  if (std::string e = source->open(); !e.empty()) {
    spdlog::error("cameras: {} (serving CAMERA_ERROR until the camera comes)", e);
  } else if (e = source->start(); !e.empty()) {
    spdlog::error("cameras: {} (serving CAMERA_ERROR until the camera comes)", e);
  } else {
    camera_ok = true;
    spdlog::info("cameras: {} driver streaming", config.cameras.driver);
  }

  plc_ = std::make_unique<protocol::PlcServer>(config.modbus, *this);
  if (Status st = plc_->start(); !st) {
    plc_.reset();
    return Status::Fail("modbus: " + st.error());
  }
  plc_->set_recipe(0);
  if (!camera_ok) plc_->set_camera_error(true);
  spdlog::info("modbus: listening on {}:{}", config.modbus.listen, plc_->bound_port());
  camera_status_.publish(CameraStatus{source->state(), camera_ok, source->counters()});
  if (config.http.enabled) {
    // The status page is for people; the PLC is served whether or not it can listen.
    http_ = std::make_unique<StatusHttpServer>(config.http, *this);
    if (Status st = http_->start(); !st) {
      spdlog::error("{} (the status page is off; the PLC is served)", st.error());
      http_.reset();
    } else {
      spdlog::info("http: status page on http://{}:{}/", config.http.listen, http_->bound_port());
    }
  }

  int watchdog_enabled = sd_watchdog_enabled(0, &watchdog_usec_);
  if (watchdog_enabled <= 0) watchdog_usec_ = 0;
  camera_alive_ns_ = now_ns();
  stopping_ = false;
  camera_thread_ =
      std::thread([this, src = std::move(source)]() mutable { camera_loop(std::move(src)); });
  worker_thread_ = std::thread([this] { worker_loop(); });
  started_ = true;

  sd_notifyf(0, "READY=1\nSTATUS=serving Modbus on %s:%d\nMAINPID=%d", config.modbus.listen.c_str(),
             plc_->bound_port(), static_cast<int>(getpid()));
  spdlog::info("ready{}", watchdog_usec_ ? fmt::format(" (watchdog {} ms)", watchdog_usec_ / 1000)
                                         : std::string());
  return Status::Ok();
}

Status Daemon::reload(const std::string& config_path) {
  sd_notify(0, "RELOADING=1");
  auto config = config::load_config(config_path);
  Status result = Status::Ok();
  if (!config) {
    result = Status::Fail(config.error());
  } else if (auto built = build_settings(*config); !built) {
    result = Status::Fail(built.error());
  } else {
    {
      std::lock_guard lock(settings_mutex_);
      settings_ = *built;
    }
    settings_generation_.fetch_add(1);
    spdlog::set_level(spd_level(config->log.level));
    if (section_fingerprint(config_path, "modbus") != modbus_fingerprint_)
      spdlog::warn("reload: modbus: changed; it takes effect at the next start");
    if (section_fingerprint(config_path, "cameras") != cameras_fingerprint_)
      spdlog::warn("reload: cameras: changed; it takes effect at the next start");
    const int recipe = active_recipe_.load();
    if (config->recipe_pipeline(recipe) == nullptr) {
      spdlog::warn("reload: active recipe {} no longer exists; back to recipe 0", recipe);
      active_recipe_ = 0;
      if (plc_) plc_->set_recipe(0);
    }
    spdlog::info("reload: {} applied", config_path);
  }
  if (!result) spdlog::error("reload rejected, running configuration kept: {}", result.error());
  sd_notify(0, "READY=1");
  return result;
}

void Daemon::stop() {
  if (!started_) return;
  started_ = false;
  sd_notify(0, "STOPPING=1");
  // The PLC side first, so nothing new arrives while the threads wind down.
  if (plc_) plc_->stop();
  stopping_ = true;
  if (http_) http_->stop();  // after Modbus: a LOCATE from the page then ends at once
  capture_queue_.close();
  if (camera_thread_.joinable()) camera_thread_.join();
  job_queue_.close();
  if (worker_thread_.joinable()) worker_thread_.join();
  spdlog::info("stopped");
}

bool Daemon::on_locate(std::uint16_t request_id) {
  if (stopping_ || in_flight_.exchange(true)) return false;
  if (!capture_queue_.try_push(CaptureRequest{request_id, Clock::now()})) {
    in_flight_ = false;
    return false;
  }
  return true;
}

bool Daemon::on_recipe(std::uint16_t recipe_number) {
  const auto s = settings();
  if (!s || s->config.recipe_pipeline(recipe_number) == nullptr) {
    spdlog::warn("recipe {}: no such recipe (BAD_INDEX)", recipe_number);
    return false;
  }
  active_recipe_ = recipe_number;
  spdlog::info("recipe {} active", recipe_number);
  return true;
}

void Daemon::on_reset() {
  probe_camera_now_ = true;
  spdlog::info("reset requested by the PLC");
}

void Daemon::camera_loop(std::unique_ptr<drivers::StereoSource> source) {
  using std::chrono::milliseconds;
  bool camera_ok = source->state() == drivers::SourceState::kStreaming;
  auto next_probe = Clock::now();

  // A grab in slices, so a stop request is seen within ~250 ms even with a long timeout.
  auto grab = [&](milliseconds total) -> drivers::GrabResult {
    const auto deadline = Clock::now() + total;
    for (;;) {
      const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now());
      auto r = source->grab(std::clamp(left, milliseconds(1), milliseconds(250)));
      const auto* err = std::get_if<drivers::GrabError>(&r);
      if (err == nullptr || err->code != drivers::GrabErrorCode::kTimeout || stopping_ ||
          Clock::now() >= deadline)
        return r;
    }
  };
  auto mark_lost = [&](const std::string& why) {
    if (camera_ok) spdlog::error("camera lost: {} (CAMERA_ERROR until it is back)", why);
    camera_ok = false;
    plc_->set_camera_error(true);
    next_probe = Clock::now() + milliseconds(settings()->config.server.reconnect_interval_ms);
  };

  // For the status page: published when something changed (a pointer swap, never a wait).
  const auto first = camera_status_.latest();
  CameraStatus shown = first.value ? *first.value : CameraStatus{};
  auto publish_camera_status = [&] {
    const CameraStatus now{source->state(), camera_ok, source->counters()};
    const auto& a = now.counters;
    const auto& b = shown.counters;
    if (now.state != shown.state || now.ok != shown.ok || a.pairs != b.pairs ||
        a.incomplete_frames != b.incomplete_frames || a.timeouts != b.timeouts ||
        a.reconnects != b.reconnects || a.unpaired_frames != b.unpaired_frames) {
      shown = now;
      camera_status_.publish(now);
    }
  };
  while (!stopping_) {
    camera_alive_ns_ = now_ns();
    const auto s = settings();
    if (camera_ok && source->state() == drivers::SourceState::kLost)
      mark_lost("source reports lost");
    publish_camera_status();

    if (!camera_ok && (probe_camera_now_.exchange(false) || Clock::now() >= next_probe)) {
      // Recovery: re-open a source that never opened, then prove it with one pair.
      std::string e;
      if (source->state() == drivers::SourceState::kClosed) e = source->open();
      if (e.empty() && source->state() == drivers::SourceState::kOpen) e = source->start();
      if (e.empty()) {
        auto r = grab(milliseconds(s->config.server.grab_timeout_ms));
        if (const auto* err = std::get_if<drivers::GrabError>(&r)) e = err->message;
      }
      if (e.empty()) {
        camera_ok = true;
        plc_->set_camera_error(false);
        spdlog::info("camera back");
      } else {
        next_probe = Clock::now() + milliseconds(s->config.server.reconnect_interval_ms);
      }
    }

    auto request = capture_queue_.pop_for(milliseconds(100));
    if (!request) continue;
    PipelineJob job;
    job.request = *request;
    if (!camera_ok) {
      job.camera_error = "camera not available";
    } else {
      auto r = grab(milliseconds(s->config.server.grab_timeout_ms));
      if (auto* frame = std::get_if<drivers::StereoFrame>(&r)) {
        plc_->publish_captured(request->request_id);
        job.frame = std::move(*frame);
      } else {
        const auto& err = std::get<drivers::GrabError>(r);
        job.camera_error = std::string(drivers::to_string(err.code)) + ": " + err.message;
        if (err.code != drivers::GrabErrorCode::kIncomplete) mark_lost(job.camera_error);
      }
    }
    publish_camera_status();
    // Capacity 1 and one request in flight: there is always room.
    if (!job_queue_.try_push(std::move(job))) in_flight_ = false;
  }
  source->stop();
  source->close();
}

void Daemon::worker_loop() {
  std::map<int, Pipeline> pipelines;  // per recipe, built on first use with the current settings
  std::uint64_t generation = settings_generation_.load();
  std::shared_ptr<const DaemonSettings> s = settings();
  ResultsJournal journal;
  DiagnosticsStore diagnostics;
  auto apply_outputs = [&] {
    if (journal.path() != s->config.output.journal) {
      if (Status st = journal.open(s->config.output.journal); !st) spdlog::error("{}", st.error());
    }
    if (Status st = diagnostics.configure(s->config.diagnostics); !st)
      spdlog::error("{}", st.error());
  };
  apply_outputs();
  auto last_ping = Clock::now() - std::chrono::hours(1);

  for (;;) {
    // The watchdog is fed from here: this loop and the camera loop are the work.
    if (watchdog_usec_ > 0) {
      const auto interval = std::chrono::microseconds(watchdog_usec_ / 4);
      const bool camera_alive =
          now_ns() - camera_alive_ns_.load() < static_cast<std::int64_t>(watchdog_usec_ / 2) * 1000;
      if (camera_alive && Clock::now() - last_ping >= interval) {
        sd_notify(0, "WATCHDOG=1");
        last_ping = Clock::now();
      }
    }
    auto job = job_queue_.pop_for(std::chrono::milliseconds(200));
    if (!job) {
      if (stopping_) break;
      continue;
    }
    if (const auto g = settings_generation_.load(); g != generation) {
      generation = g;
      s = settings();
      pipelines.clear();
      apply_outputs();
    }

    RequestRecord record;
    auto& out = record.outcome;
    out.request_id = job->request.request_id;
    record.recipe = active_recipe_.load();
    PipelineResult result;
    if (!job->frame) {
      out.status = PlcStatus::kCameraError;
      record.message = job->camera_error;
    } else {
      out.frame_seq = static_cast<std::uint32_t>(job->frame->sequence);
      auto it = pipelines.find(record.recipe);
      if (it == pipelines.end()) {
        const PipelineOptions* options = s->config.recipe_pipeline(record.recipe);
        auto created = Pipeline::create(s->calibration, options ? *options : s->config.pipeline);
        if (created)
          it = pipelines.emplace(record.recipe, std::move(*created)).first;
        else
          record.message = created.error();
      }
      if (it != pipelines.end()) {
        result = it->second.run(job->frame->left.image, job->frame->right.image);
        record.message = result.message;
        if (!result.ok) {
          out.status = PlcStatus::kPipelineError;
        } else if (result.labels.empty()) {
          out.status = PlcStatus::kNoLabel;
        } else {
          out.status = PlcStatus::kOk;
          out.labels.reserve(result.labels.size());
          for (const auto& label : result.labels)
            out.labels.push_back(s->robot_from_cam ? to_robot_frame(label, *s->robot_from_cam)
                                                   : label);
        }
      } else {
        out.status = PlcStatus::kPipelineError;
      }
    }
    out.cycle_ms = static_cast<std::uint32_t>(
        std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - job->request.trigger)
            .count());
    // Cleared before the outcome is posted: once the PLC sees done_id it may send the next
    // LOCATE at once, and that must not find this request still marked in flight (BUSY). The
    // protocol itself refuses a LOCATE until it has applied this outcome.
    in_flight_ = false;
    plc_->publish_outcome(out);

    // Everything below happens after the PLC has its result: it must not add to cycle_ms.
    metrics_.record_request(out.status, out.cycle_ms, job->frame ? &result.timing : nullptr);
    const std::string status(protocol::status_name(out.status));
    if (!out.labels.empty()) {
      const auto& c = out.labels[0].centroid_mm;
      spdlog::info(
          "request {}: {} labels={} cycle_ms={} frame_seq={} recipe={} best=({:.1f}, "
          "{:.1f}, {:.1f}) mm",
          out.request_id, status, out.labels.size(), out.cycle_ms, out.frame_seq, record.recipe,
          c[0], c[1], c[2]);
    } else {
      spdlog::info("request {}: {} labels=0 cycle_ms={} frame_seq={} recipe={} ({})",
                   out.request_id, status, out.cycle_ms, out.frame_seq, record.recipe,
                   record.message);
    }
    if (journal.is_open()) {
      nlohmann::json line;
      line["time"] = utc_iso8601();
      line["request_id"] = out.request_id;
      line["status"] = status;
      line["recipe"] = record.recipe;
      line["frame_seq"] = out.frame_seq;
      line["cycle_ms"] = out.cycle_ms;
      line["frame"] = s->robot_from_cam ? "robot" : "camera";
      line["message"] = record.message;
      if (job->frame) line["source"] = job->frame->source_name;
      nlohmann::json published = nlohmann::json::array();
      for (const auto& l : out.labels) {
        published.push_back({{"centroid_mm", vec_json(l.centroid_mm)},
                             {"x_axis", vec_json(l.x_axis)},
                             {"y_axis", vec_json(l.y_axis)},
                             {"z_axis", vec_json(l.z_axis)},
                             {"score", l.score},
                             {"matches", l.matches}});
      }
      line["labels"] = std::move(published);
      if (job->frame) {
        try {
          line["pipeline"] = nlohmann::json::parse(to_json(result));
        } catch (const nlohmann::json::exception&) {
          line["pipeline"] = nullptr;
        }
      }
      if (Status st = journal.append(line.dump()); !st) spdlog::error("{}", st.error());
    }
    if (diagnostics.enabled() && job->frame) {
      const cv::Mat image =
          annotate(job->frame->left.image, job->frame->right.image, result, s->calibration);
      auto saved = diagnostics.save(image, out.request_id, status, out.status != PlcStatus::kOk);
      if (!saved) spdlog::warn("{}", saved.error());
    }
    if (job->frame) {
      record.left = job->frame->left.image;  // shared: nobody writes a captured image
      record.right = job->frame->right.image;
    }
    record.result = std::move(result);
    record.settings = s;
    record.finished = std::chrono::system_clock::now();
    latest_.publish(std::move(record));
  }
}

}  // namespace labelpose::server
