// SPDX-License-Identifier: Apache-2.0
// `labelpose`: the command-line front end; dispatches to one subcommand.
#include <cstdio>
#include <cstdlib>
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
        int rc = c.run(labelpose::tools::Args(argv + 2, argv + argc));
        // What a command printed and stdout could not take (a full disk, say) is an error like
        // any other, not an exit 0 with the output lost.
        if ((std::fflush(stdout) != 0 || std::ferror(stdout) != 0) && rc == 0) {
          std::fprintf(stderr, "labelpose %s: cannot write to stdout\n", c.name);
          rc = 2;
        }
#ifdef LABELPOSE_QUICK_EXIT
        // `detect` is run once per pair by scripts, and ~3 ms of such a run went to the static
        // destructors and exit handlers of the libraries (OpenCV, TBB, protobuf, ...), which a
        // process about to end does not need: the command has written and closed its files,
        // and stdout is flushed above. Sanitizer builds exit normally, so that their checks at
        // exit run.
        if (std::strcmp(c.name, "detect") == 0) std::_Exit(rc);
#endif
        return rc;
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
