// SPDX-License-Identifier: Apache-2.0
// The daemon's threads: capture on request, run the pipeline, publish, log, journal, diagnose.
#include "server/daemon.hpp"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "drivers/source_factory.hpp"
#include "pipeline/annotate.hpp"
#include "pipeline/pipeline.hpp"
#include "pipeline/result_json.hpp"
#include "pipeline/warm_up.hpp"
#include "server/diagnostics_store.hpp"
#include "server/status_http.hpp"

namespace labelpose::server {

using protocol::PlcStatus;
using Clock = std::chrono::steady_clock;

namespace {

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
      .count();
}

// One section of the file as parsed YAML, re-emitted: equal for equal content whatever the
// comments and layout, so a reload tells which sections changed.
std::string section_fingerprint(const std::string& yaml_text, const char* section) {
  try {
    return YAML::Dump(YAML::Load(yaml_text)[section]);
  } catch (const YAML::Exception&) {
    return "";
  }
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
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

namespace {

// The pipeline of `recipe` (the default one for recipe 0 or a number without a recipe).
Result<Pipeline> make_pipeline(const DaemonSettings& s, int recipe) {
  const PipelineOptions* options = s.config.recipe_pipeline(recipe);
  return Pipeline::create(s.calibration, options ? *options : s.config.pipeline);
}

// Builds the pipeline of `recipe` and runs it once on a pair made from the calibration, so that
// the PLC's first request after a start, a reload or a recipe change does not pay for the first
// run's allocations and lazily built tables (about 70 ms on the sample rig: the warm-up pair's
// first run takes 110 ms, the next 40 ms). Nothing when it cannot be built: the request that
// needs it reports why.
// `pair`: the warm-up pair of s's calibration, made here on first use and kept by the caller
// until the settings change (about 0.1 s to render).
void warm_pipeline(const DaemonSettings& s, int recipe, std::pair<cv::Mat, cv::Mat>& pair,
                   std::map<int, Pipeline>& pipelines) {
  if (pipelines.count(recipe) > 0) return;
  auto created = make_pipeline(s, recipe);
  if (!created) return;
  if (pair.first.empty()) pair = warm_up_pair(s.calibration);
  const auto& [left, right] = pair;
  if (!left.empty()) {
    const auto t0 = std::chrono::steady_clock::now();
    const PipelineResult r = created->run(left, right);
    spdlog::info(
        "pipeline for recipe {}: warmed up in {:.0f} ms ({} of {} labels found in the "
        "warm-up pair)",
        recipe,
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count(),
        r.labels.size(), kWarmUpLabels);
  }
  pipelines.emplace(recipe, std::move(*created));
}

}  // namespace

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
    const std::string text = read_text(config_path);
    auto s = std::make_shared<DaemonSettings>(**built);
    s->cameras_fingerprint = section_fingerprint(text, "cameras");
    s->modbus_fingerprint = section_fingerprint(text, "modbus");
    std::lock_guard lock(settings_mutex_);
    settings_ = std::move(s);
  }
  // Before the listener: the first request the PLC makes is already recorded.
  recorder_.start(config.output.journal);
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
    recorder_.stop();
    return Status::Fail(st.error());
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
  // Warm before READY=1: a PLC that waits for the service to be up gets a warm first cycle.
  std::map<int, Pipeline> pipelines;
  std::pair<cv::Mat, cv::Mat> warm_pair;
  warm_pipeline(*settings_, 0, warm_pair, pipelines);
  worker_thread_ =
      std::thread([this, p = std::move(pipelines), w = std::move(warm_pair)]() mutable {
        worker_loop(std::move(p), std::move(w));
      });
  started_ = true;

  sd_notifyf(0, "READY=1\nSTATUS=serving Modbus on %s:%d\nMAINPID=%d", config.modbus.listen.c_str(),
             plc_->bound_port(), static_cast<int>(getpid()));
  spdlog::info("ready{}", watchdog_usec_ ? fmt::format(" (watchdog {} ms)", watchdog_usec_ / 1000)
                                         : std::string());
  return Status::Ok();
}

Status Daemon::reload(const std::string& config_path) {
  sd_notify(0, "RELOADING=1");
  const auto running = settings();
  const std::string text = read_text(config_path);
  auto config = text.empty() ? config::load_config(config_path)  // names the unreadable file
                             : config::parse_config(text, config_path);
  Status result = Status::Ok();
  if (!config) {
    result = Status::Fail(config.error());
  } else if (auto built = build_settings(*config); !built) {
    result = Status::Fail(built.error());
  } else {
    auto s = std::make_shared<DaemonSettings>(**built);
    s->cameras_fingerprint = section_fingerprint(text, "cameras");
    s->modbus_fingerprint = section_fingerprint(text, "modbus");
    // The one part that can still fail: binding a new address. Done before the swap, so a
    // refused modbus section leaves everything as it was.
    const bool modbus_changed = s->modbus_fingerprint != running->modbus_fingerprint;
    if (modbus_changed && plc_) {
      if (Status st = plc_->reconfigure(config->modbus); !st) result = Status::Fail(st.error());
    }
    if (result) {
      {
        std::lock_guard lock(settings_mutex_);
        settings_ = s;
      }
      settings_generation_.fetch_add(1);
      spdlog::set_level(spd_level(config->log.level));
      if (modbus_changed)
        spdlog::info("reload: modbus: now listening on {}:{}", config->modbus.listen,
                     plc_ ? plc_->bound_port() : 0);
      if (s->cameras_fingerprint != running->cameras_fingerprint)
        spdlog::info("reload: cameras: changed; the camera thread re-opens the source");
      if (config->output.journal != running->config.output.journal)
        recorder_.set_journal(config->output.journal);
      // http: a changed section restarts the status page; a new address that cannot be bound
      // keeps the old page (logged with the key). For people only: it never rejects the reload.
      http_ = reload_status_http(std::move(http_), config->http, *this);
      const int recipe = active_recipe_.load();
      if (config->recipe_pipeline(recipe) == nullptr) {
        spdlog::warn("reload: active recipe {} no longer exists; back to recipe 0", recipe);
        active_recipe_ = 0;
        if (plc_) plc_->set_recipe(0);
      }
      spdlog::info("reload: {} applied", config_path);
    }
  }
  if (!result) spdlog::error("reload rejected, running configuration kept: {}", result.error());
  const auto now = settings();
  sd_notifyf(0, "READY=1\nSTATUS=serving Modbus on %s:%d", now->config.modbus.listen.c_str(),
             modbus_port());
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
  // A LOCATE accepted but never captured: the PLC saw its ack and no done_id; say so.
  while (auto left = capture_queue_.pop_for(std::chrono::milliseconds(0))) {
    RequestEntry e;
    e.time = utc_iso8601_now();
    e.request_id = left->request_id;
    e.command = static_cast<std::uint16_t>(protocol::Command::kLocate);
    e.status = "ABORTED";
    e.answered_by = "daemon";
    e.recipe = active_recipe_.load();
    e.message = "the daemon stopped before the pair was captured";
    recorder_.record(std::move(e));
  }
  job_queue_.close();
  if (worker_thread_.joinable()) worker_thread_.join();
  recorder_.stop();  // last: everything above may still record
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

void Daemon::on_answered(const protocol::AnsweredRequest& a) {
  metrics_.record_request(a.status, -1, nullptr);
  RequestEntry e;
  e.time = utc_iso8601_now();
  e.request_id = a.request_id;
  e.command = a.command;
  e.argument = a.argument;
  e.status = std::string(protocol::status_name(a.status));
  e.answered_by = "modbus";
  e.recipe = active_recipe_.load();
  e.frame_seq = a.frame_seq;
  e.cycle_ms = a.cycle_ms;
  e.label_count = a.label_count;
  e.result_index = a.result_index;
  if (a.label) e.labels.push_back(*a.label);
  if (const auto s = settings()) e.frame = s->robot_from_cam ? "robot" : "camera";
  if (a.status == PlcStatus::kCameraError) {
    std::lock_guard lock(camera_error_mutex_);
    e.message = "camera not available: " + camera_error_text_;
  }
  if (a.status == PlcStatus::kBusy) e.message = "a LOCATE is running";
  recorder_.record(std::move(e));
}

void Daemon::camera_loop(std::unique_ptr<drivers::StereoSource> source) {
  using std::chrono::milliseconds;
  bool camera_ok = source->state() == drivers::SourceState::kStreaming;
  auto next_probe = Clock::now();

  // A grab in slices, so a stop request is seen within ~250 ms even with a long timeout.
  auto grab = [&](milliseconds total) -> drivers::GrabResult {
    const auto deadline = Clock::now() + total;
    const std::uint64_t incomplete_before = source->counters().incomplete_frames;
    for (;;) {
      const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now());
      auto r = source->grab(std::clamp(left, milliseconds(1), milliseconds(250)));
      auto* err = std::get_if<drivers::GrabError>(&r);
      if (err == nullptr || err->code != drivers::GrabErrorCode::kTimeout || stopping_ ||
          Clock::now() >= deadline) {
        // A driver drops incomplete frames and then times out; say that frames did come.
        const std::uint64_t incomplete = source->counters().incomplete_frames - incomplete_before;
        if (err != nullptr && incomplete > 0)
          err->message += " (" + std::to_string(incomplete) + " incomplete frames dropped)";
        return r;
      }
    }
  };
  // Why the camera is not available, for the CAMERA_ERROR lines the Modbus thread records.
  auto set_camera_error_text = [&](const std::string& why) {
    std::lock_guard lock(camera_error_mutex_);
    camera_error_text_ = why;
  };
  std::string probe_failure_kind;  // the last probe failure logged: logged again when it changes
  auto mark_lost = [&](const std::string& why) {
    if (camera_ok) spdlog::error("camera lost: {} (CAMERA_ERROR until it is back)", why);
    set_camera_error_text(why);
    probe_failure_kind.clear();
    camera_ok = false;
    plc_->set_camera_error(true);
    next_probe = Clock::now() + milliseconds(settings()->config.server.reconnect_interval_ms);
  };

  std::string source_fingerprint = settings()->cameras_fingerprint;
  std::uint64_t reconnects_seen = source->counters().reconnects;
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
    if (s->cameras_fingerprint != source_fingerprint) {
      // A reload changed `cameras:`: this thread owns the source, so it swaps it here, between
      // two requests. A new source that does not open is a lost camera, probed as usual.
      source_fingerprint = s->cameras_fingerprint;
      source->stop();
      source->close();
      if (auto fresh = drivers::make_source(s->config.cameras)) source = std::move(fresh);
      reconnects_seen = source->counters().reconnects;
      std::string e = source->open();
      if (e.empty()) e = source->start();
      if (e.empty()) {
        camera_ok = true;
        plc_->set_camera_error(false);
        spdlog::info("cameras: re-opened, {} driver streaming", s->config.cameras.driver);
      } else {
        camera_ok = true;  // so mark_lost logs the loss once
        mark_lost("re-opened with the new settings: " + e);
      }
    }
    // A source that reconnects by itself may be lost and back between two looks here (its
    // reconnect can take less than one 100 ms poll): the loss is reported all the same, and the
    // camera proved with one pair like after any other loss.
    const std::uint64_t reconnects = source->counters().reconnects;
    if (camera_ok && source->state() == drivers::SourceState::kLost) {
      mark_lost("source reports lost: " + source->last_loss());
    } else if (camera_ok && reconnects != reconnects_seen) {
      mark_lost("source was lost and reconnected: " + source->last_loss());
    }
    reconnects_seen = reconnects;
    publish_camera_status();

    if (!camera_ok && (probe_camera_now_.exchange(false) || Clock::now() >= next_probe)) {
      // Recovery: re-open a source that never opened, then prove it with one pair.
      std::string e;
      std::string kind = "open";
      if (source->state() == drivers::SourceState::kClosed) e = source->open();
      if (e.empty() && source->state() == drivers::SourceState::kOpen) e = source->start();
      if (e.empty()) {
        auto r = grab(milliseconds(s->config.server.grab_timeout_ms));
        if (const auto* err = std::get_if<drivers::GrabError>(&r)) {
          e = std::string(drivers::to_string(err->code)) + ": " + err->message;
          kind = drivers::to_string(err->code);
          if (err->message.find("incomplete frames") != std::string::npos) kind += "+incomplete";
        }
      }
      if (e.empty()) {
        camera_ok = true;
        set_camera_error_text("");
        plc_->set_camera_error(false);
        spdlog::info("camera back");
      } else {
        // Said once per kind of failure (lost, timeout, incomplete frames...), not per probe.
        if (kind != probe_failure_kind) spdlog::warn("camera still not available: {}", e);
        probe_failure_kind = kind;
        set_camera_error_text(e);
        next_probe = Clock::now() + milliseconds(s->config.server.reconnect_interval_ms);
      }
    }

    auto request = capture_queue_.pop_for(milliseconds(100));
    if (!request) continue;
    PipelineJob job;
    job.request = *request;
    if (!camera_ok) {
      std::lock_guard lock(camera_error_mutex_);
      job.camera_error = "camera not available: " + camera_error_text_;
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

void Daemon::worker_loop(std::map<int, Pipeline> pipelines, std::pair<cv::Mat, cv::Mat> warm_pair) {
  // Per recipe, built with the current settings: the active recipe's while idle (warmed up),
  // any other on first use.
  std::uint64_t generation = settings_generation_.load();
  std::shared_ptr<const DaemonSettings> s = settings();
  DiagnosticsStore diagnostics;
  auto apply_outputs = [&] {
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
    if (const auto g = settings_generation_.load(); g != generation) {
      generation = g;
      s = settings();
      pipelines.clear();
      warm_pair = {};  // the calibration may have changed
      apply_outputs();
    }
    if (!job) {
      if (stopping_) break;
      // Idle: a reload or a SELECT since the last request leaves the active recipe cold.
      warm_pipeline(*s, active_recipe_.load(), warm_pair, pipelines);
      continue;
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
        auto created = make_pipeline(*s, record.recipe);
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
    const std::string answered_at = utc_iso8601_now();  // before the PLC can send its next request
    plc_->publish_outcome(out);

    // Everything below happens after the PLC has its result: it must not add to cycle_ms.
    metrics_.record_request(out.status, out.cycle_ms, job->frame ? &result.timing : nullptr);
    const std::string status(protocol::status_name(out.status));
    RequestEntry entry;
    entry.time = answered_at;
    entry.request_id = out.request_id;
    entry.command = static_cast<std::uint16_t>(protocol::Command::kLocate);
    entry.status = status;
    entry.answered_by = "pipeline";
    entry.recipe = record.recipe;
    entry.frame_seq = out.frame_seq;
    entry.cycle_ms = out.cycle_ms;
    entry.label_count = static_cast<std::uint16_t>(std::min<std::size_t>(out.labels.size(), 65535));
    entry.frame = s->robot_from_cam ? "robot" : "camera";
    entry.message = record.message;
    entry.labels = out.labels;
    if (job->frame) {
      entry.source = job->frame->source_name;
      entry.pipeline = nlohmann::json::parse(to_json(result), nullptr, false);
      if (entry.pipeline.is_discarded()) entry.pipeline = nullptr;
    }
    recorder_.record(std::move(entry));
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
