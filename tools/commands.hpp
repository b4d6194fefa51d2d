// SPDX-License-Identifier: Apache-2.0
// The `labelpose` subcommands. Each takes the arguments after its name and returns the exit code
// (0 success, 1 a negative result such as a failed check, 2 bad input or usage).
#pragma once

#include <opencv2/imgcodecs.hpp>  // IMREAD_* only; drivers/image_codecs.hpp decodes
#include <string>
#include <vector>

#include "drivers/image_file.hpp"

namespace labelpose::tools {

using Args = std::vector<std::string>;

int detect_command(const Args& args);       // tools/detect_command.cpp
int grab_command(const Args& args);         // tools/grab_command.cpp
int cameras_command(const Args& args);      // tools/cameras_command.cpp
int calibrate_command(const Args& args);    // tools/calibrate_command.cpp
int check_calib_command(const Args& args);  // tools/check_calib_command.cpp
int handeye_command(const Args& args);      // tools/handeye_command.cpp
int trigger_command(const Args& args);      // tools/trigger_command.cpp

/// An image file given on the command line, as 8-bit gray: read like the files driver reads its
/// images (the header's size checked before decoding), or empty with the reason in `why`.
inline cv::Mat read_gray_image(const std::string& path, std::string& why) {
  return drivers::read_image_file(path, cv::IMREAD_GRAYSCALE, why);
}

}  // namespace labelpose::tools
