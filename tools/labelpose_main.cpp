// SPDX-License-Identifier: Apache-2.0
// `labelpose`: the command-line front end; dispatches to one subcommand.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "tools/commands.hpp"

namespace {

struct Command {
  const char* name;
  int (*run)(const labelpose::tools::Args&);
  const char* summary;
};

constexpr Command kCommands[] = {
    {"detect", labelpose::tools::detect_command, "locate labels in one stereo pair"},
    {"grab", labelpose::tools::grab_command, "record pairs through the configured cameras"},
    {"cameras", labelpose::tools::cameras_command, "list the cameras Aravis sees"},
    {"calibrate", labelpose::tools::calibrate_command, "stereo calibration from chessboards"},
    {"check-calib", labelpose::tools::check_calib_command, "verify a calibration on a board pair"},
    {"handeye", labelpose::tools::handeye_command, "solve robot_from_cam (eye-to-hand)"},
    {"trigger", labelpose::tools::trigger_command, "PLC stand-in: LOCATE over Modbus TCP"},
};

void usage(std::FILE* out) {
  std::fprintf(out, "usage: labelpose <command> [options]\n\ncommands:\n");
  for (const auto& c : kCommands) std::fprintf(out, "  %-12s %s\n", c.name, c.summary);
  std::fprintf(out, "\n'labelpose <command> --help' describes each command's options.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  for (const auto& c : kCommands) {
    if (std::strcmp(argv[1], c.name) == 0) {
      try {
        return c.run(labelpose::tools::Args(argv + 2, argv + argc));
      } catch (const std::exception& e) {
        std::fprintf(stderr, "labelpose %s: %s\n", c.name, e.what());
        return 2;
      }
    }
  }
  std::fprintf(stderr, "labelpose: unknown command '%s'\n", argv[1]);
  usage(stderr);
  return 2;
}
