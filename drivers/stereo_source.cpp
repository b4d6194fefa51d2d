// SPDX-License-Identifier: Apache-2.0
// Names of the StereoSource states and error codes, for logs and JSON.
#include "drivers/stereo_source.hpp"

namespace labelpose::drivers {

const char* to_string(SourceState s) {
  switch (s) {
    case SourceState::kClosed:
      return "closed";
    case SourceState::kOpen:
      return "open";
    case SourceState::kStreaming:
      return "streaming";
    case SourceState::kLost:
      return "lost";
  }
  return "unknown";
}

const char* to_string(GrabErrorCode c) {
  switch (c) {
    case GrabErrorCode::kNotStreaming:
      return "not_streaming";
    case GrabErrorCode::kTimeout:
      return "timeout";
    case GrabErrorCode::kCameraLost:
      return "camera_lost";
    case GrabErrorCode::kIncomplete:
      return "incomplete";
    case GrabErrorCode::kEndOfData:
      return "end_of_data";
    case GrabErrorCode::kIo:
      return "io";
  }
  return "unknown";
}

}  // namespace labelpose::drivers
