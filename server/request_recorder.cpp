// SPDX-License-Identifier: Apache-2.0
// RequestRecorder: a queue drained by one thread into spdlog and the JSON-lines journal.
#include "server/request_recorder.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <ctime>

#include "server/results_journal.hpp"

namespace labelpose::server {

namespace {

nlohmann::json vec_json(const cv::Vec3d& v) { return nlohmann::json::array({v[0], v[1], v[2]}); }

nlohmann::json entry_json(const RequestEntry& e) {
  nlohmann::json line;
  line["time"] = e.time;
  line["request_id"] = e.request_id;
  line["command"] = command_name(e.command);
  line["argument"] = e.argument;
  line["status"] = e.status;
  line["answered_by"] = e.answered_by;
  line["recipe"] = e.recipe;
  line["frame_seq"] = e.frame_seq;
  line["cycle_ms"] = e.cycle_ms;
  line["label_count"] = e.label_count;
  line["result_index"] = e.result_index;
  line["frame"] = e.frame;
  line["message"] = e.message;
  if (!e.source.empty()) line["source"] = e.source;
  nlohmann::json labels = nlohmann::json::array();
  for (const auto& l : e.labels) {
    labels.push_back({{"centroid_mm", vec_json(l.centroid_mm)},
                      {"x_axis", vec_json(l.x_axis)},
                      {"y_axis", vec_json(l.y_axis)},
                      {"z_axis", vec_json(l.z_axis)},
                      {"score", l.score},
                      {"matches", l.matches}});
  }
  line["labels"] = std::move(labels);
  if (!e.pipeline.is_null()) line["pipeline"] = e.pipeline;
  return line;
}

void log_entry(const RequestEntry& e) {
  const std::string command = command_name(e.command);
  if (e.command == static_cast<std::uint16_t>(protocol::Command::kLocate) &&
      e.answered_by == "pipeline") {
    if (!e.labels.empty()) {
      const auto& c = e.labels[0].centroid_mm;
      spdlog::info(
          "request {}: {} {} labels={} cycle_ms={} frame_seq={} recipe={} best=({:.1f}, {:.1f}, "
          "{:.1f}) mm",
          e.request_id, e.status, command, e.label_count, e.cycle_ms, e.frame_seq, e.recipe, c[0],
          c[1], c[2]);
    } else {
      spdlog::info("request {}: {} {} labels=0 cycle_ms={} frame_seq={} recipe={} ({})",
                   e.request_id, e.status, command, e.cycle_ms, e.frame_seq, e.recipe, e.message);
    }
    return;
  }
  if (!e.labels.empty()) {
    const auto& c = e.labels[0].centroid_mm;
    spdlog::info("request {}: {} {} {} labels={} frame_seq={} ({:.1f}, {:.1f}, {:.1f}) mm ({})",
                 e.request_id, e.status, command, e.argument, e.label_count, e.frame_seq, c[0],
                 c[1], c[2], e.answered_by);
    return;
  }
  spdlog::info("request {}: {} {} {} labels={}{}{} ({})", e.request_id, e.status, command,
               e.argument, e.label_count, e.message.empty() ? "" : " ", e.message, e.answered_by);
}

}  // namespace

std::string command_name(std::uint16_t command) {
  switch (command) {
    case static_cast<std::uint16_t>(protocol::Command::kLocate):
      return "LOCATE";
    case static_cast<std::uint16_t>(protocol::Command::kSelect):
      return "SELECT";
    case static_cast<std::uint16_t>(protocol::Command::kReset):
      return "RESET";
    case static_cast<std::uint16_t>(protocol::Command::kRecipe):
      return "RECIPE";
    default:
      return "COMMAND_" + std::to_string(command);
  }
}

std::string utc_iso8601_now() {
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

RequestRecorder::~RequestRecorder() { stop(); }

void RequestRecorder::start(const std::string& journal_path) {
  if (thread_.joinable()) return;
  {
    std::lock_guard lock(mutex_);
    stopping_ = false;
    journal_change_ = journal_path;
  }
  thread_ = std::thread([this] { run(); });
}

void RequestRecorder::set_journal(const std::string& journal_path) {
  {
    std::lock_guard lock(mutex_);
    journal_change_ = journal_path;
  }
  wake_.notify_one();
}

void RequestRecorder::record(RequestEntry entry) {
  {
    std::lock_guard lock(mutex_);
    if (pending_.size() >= kMaxPending) {
      ++dropped_;
      return;
    }
    pending_.push_back(std::move(entry));
  }
  wake_.notify_one();
}

void RequestRecorder::stop() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_one();
  thread_.join();
}

std::uint64_t RequestRecorder::written() const {
  std::lock_guard lock(mutex_);
  return written_;
}

std::uint64_t RequestRecorder::dropped() const {
  std::lock_guard lock(mutex_);
  return dropped_;
}

void RequestRecorder::run() {
  ResultsJournal journal;
  std::string wanted;      // the configured path; "" = no journal
  std::string last_error;  // so a journal that stays unwritable is not reported per request
  std::uint64_t not_journaled = 0;
  std::uint64_t dropped_reported = 0;
  auto report = [&](const std::string& error, std::uint16_t request_id) {
    ++not_journaled;
    if (error != last_error)
      spdlog::error("{} (request {} not journaled; counted, not logged, until it works again)",
                    error, request_id);
    last_error = error;
  };
  for (;;) {
    std::deque<RequestEntry> batch;
    std::optional<std::string> change;
    bool stopping = false;
    std::uint64_t dropped = 0;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || journal_change_ || !pending_.empty(); });
      batch.swap(pending_);
      change.swap(journal_change_);
      stopping = stopping_;
      dropped = dropped_;
    }
    if (change && *change != wanted) {
      wanted = *change;
      journal.close();
      last_error.clear();
    }
    if (dropped != dropped_reported) {
      spdlog::error("journal: {} request records dropped (more than {} waiting to be written)",
                    dropped - dropped_reported, kMaxPending);
      dropped_reported = dropped;
    }
    for (const auto& entry : batch) {
      log_entry(entry);
      if (wanted.empty()) continue;
      if (journal.is_open() && journal.replaced()) {
        spdlog::warn("journal: {} was removed or replaced while open; writing to a new file",
                     wanted);
        journal.close();
      }
      // (Re)opened here, so a journal that could not be opened is retried with every request.
      if (!journal.is_open()) {
        if (Status st = journal.open(wanted); !st) {
          report(st.error(), entry.request_id);
          continue;
        }
      }
      if (Status st = journal.append(entry_json(entry).dump()); !st) {
        report(st.error(), entry.request_id);
        continue;
      }
      if (!last_error.empty())
        spdlog::warn("journal: {} written again; {} requests were not journaled", wanted,
                     not_journaled);
      last_error.clear();
      not_journaled = 0;
      std::lock_guard lock(mutex_);
      ++written_;
    }
    if (stopping) {
      std::lock_guard lock(mutex_);
      if (pending_.empty()) return;
    }
  }
}

}  // namespace labelpose::server
