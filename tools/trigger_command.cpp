// SPDX-License-Identifier: Apache-2.0
// `labelpose trigger`: a PLC stand-in that runs one handshake over Modbus TCP and prints JSON.
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "protocol/plc_client.hpp"
#include "protocol/register_map.hpp"
#include "tools/commands.hpp"

namespace labelpose::tools {
namespace {

constexpr const char* kUsage =
    "usage: labelpose trigger [--host H] [--port P] [--select K | --recipe N | --reset |\n"
    "                          --command C [--argument A]] [--request-id ID]\n"
    "                         [--word-order big|little] [--unit U] [--timeout-ms MS]\n"
    "                         [--poll-ms MS]\n"
    "\n"
    "Runs the PLC handshake once: writes command, argument and a new request_id in one FC16\n"
    "request, polls done_id, reads registers 100..157 and prints them as JSON.\n"
    "Without a command option it sends LOCATE. Defaults: --host 127.0.0.1 --port 1502\n"
    "--word-order big --unit 1 --timeout-ms 10000 --poll-ms 5; --request-id: ack_id + 1.\n"
    "Exit status: 0 OK or NO_LABEL, 1 any other status, 2 connection or usage error.\n";

std::optional<long> to_number(const std::string& text, long lo, long hi) {
  try {
    std::size_t used = 0;
    const long v = std::stol(text, &used, 10);
    if (used != text.size() || v < lo || v > hi) return std::nullopt;
    return v;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

const char* command_name(std::uint16_t c) {
  switch (c) {
    case static_cast<std::uint16_t>(protocol::Command::kLocate):
      return "LOCATE";
    case static_cast<std::uint16_t>(protocol::Command::kSelect):
      return "SELECT";
    case static_cast<std::uint16_t>(protocol::Command::kReset):
      return "RESET";
    case static_cast<std::uint16_t>(protocol::Command::kRecipe):
      return "RECIPE";
  }
  return "UNKNOWN";
}

}  // namespace

int trigger_command(const Args& args) {
  std::string host = "127.0.0.1";
  long port = 1502, unit = 1, timeout_ms = 10000, poll_ms = 5, request_id = 0;
  long command = static_cast<long>(protocol::Command::kLocate), argument = 0;
  int command_options = 0;
  protocol::WordOrder order = protocol::WordOrder::kBig;

  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--help" || a == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (a == "--reset") {
      command = static_cast<long>(protocol::Command::kReset);
      ++command_options;
      continue;
    }
    if (i + 1 >= args.size()) {
      std::fprintf(stderr, "labelpose trigger: %s needs a value\n%s", a.c_str(), kUsage);
      return 2;
    }
    const std::string& v = args[++i];
    auto number = [&](long lo, long hi, long& out) {
      const auto n = to_number(v, lo, hi);
      if (!n) {
        std::fprintf(stderr, "labelpose trigger: %s must be a number in %ld..%ld, not '%s'\n",
                     a.c_str(), lo, hi, v.c_str());
        return false;
      }
      out = *n;
      return true;
    };
    bool ok = true;
    if (a == "--host") {
      host = v;
    } else if (a == "--port") {
      ok = number(1, 65535, port);
    } else if (a == "--select") {
      command = static_cast<long>(protocol::Command::kSelect);
      ++command_options;
      ok = number(0, 65535, argument);
    } else if (a == "--recipe") {
      command = static_cast<long>(protocol::Command::kRecipe);
      ++command_options;
      ok = number(0, 65535, argument);
    } else if (a == "--command") {
      ++command_options;
      ok = number(0, 65535, command);
    } else if (a == "--argument") {
      ok = number(0, 65535, argument);
    } else if (a == "--request-id") {
      ok = number(1, 65535, request_id);
    } else if (a == "--unit") {
      ok = number(0, 255, unit);
    } else if (a == "--timeout-ms") {
      ok = number(1, 3600000, timeout_ms);
    } else if (a == "--poll-ms") {
      ok = number(0, 10000, poll_ms);
    } else if (a == "--word-order") {
      const auto parsed = protocol::parse_word_order(v);
      if (!parsed) {
        std::fprintf(stderr, "labelpose trigger: --word-order must be big or little, not '%s'\n",
                     v.c_str());
        return 2;
      }
      order = *parsed;
    } else {
      std::fprintf(stderr, "labelpose trigger: unknown option '%s'\n%s", a.c_str(), kUsage);
      return 2;
    }
    if (!ok) return 2;
  }
  if (command_options > 1) {
    std::fprintf(stderr,
                 "labelpose trigger: give at most one of --select, --recipe, --reset, "
                 "--command\n");
    return 2;
  }

  protocol::PlcClient client;
  if (auto st = client.connect(host, static_cast<int>(port), static_cast<int>(unit),
                               static_cast<int>(timeout_ms));
      !st) {
    std::fprintf(stderr, "labelpose trigger: %s\n", st.error().c_str());
    return 2;
  }
  if (request_id == 0) {
    auto id = client.next_request_id();
    if (!id) {
      std::fprintf(stderr, "labelpose trigger: %s\n", id.error().c_str());
      return 2;
    }
    request_id = *id;
  }
  const auto start = std::chrono::steady_clock::now();
  auto reply =
      client.run_raw(static_cast<std::uint16_t>(command), static_cast<std::uint16_t>(argument),
                     static_cast<std::uint16_t>(request_id), order, static_cast<int>(poll_ms),
                     static_cast<int>(timeout_ms));
  const double elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (!reply) {
    std::fprintf(stderr, "labelpose trigger: %s\n", reply.error().c_str());
    return 2;
  }

  const auto& r = *reply;
  const auto status = static_cast<protocol::PlcStatus>(r.status);
  nlohmann::ordered_json j;
  j["request_id"] = request_id;
  j["command"] = command_name(static_cast<std::uint16_t>(command));
  j["argument"] = argument;
  j["status"] = std::string(protocol::status_name(r.status));
  j["status_code"] = r.status;
  j["label_count"] = r.label_count;
  j["result_index"] = r.result_index;
  j["frame_seq"] = r.frame_seq;
  j["cycle_ms"] = r.cycle_ms;
  j["captured_id"] = r.captured_id;
  j["recipe"] = r.recipe;
  j["elapsed_ms"] = elapsed_ms;
  if (status == protocol::PlcStatus::kOk && r.label_count > 0) {
    j["centroid_mm"] = r.centroid_mm;
    j["x_axis"] = r.x_axis;
    j["y_axis"] = r.y_axis;
    j["z_axis"] = r.z_axis;
    j["euler"] = r.euler;
    j["quaternion_wxyz"] = r.quaternion_wxyz;
    j["score"] = r.score;
    j["matches"] = r.matches;
    j["size_mm"] = {r.long_side_mm, r.short_side_mm};
  }
  std::printf("%s\n", j.dump().c_str());
  return status == protocol::PlcStatus::kOk || status == protocol::PlcStatus::kNoLabel ? 0 : 1;
}

}  // namespace labelpose::tools
