// SPDX-License-Identifier: Apache-2.0
// Discovery of the cameras Aravis sees, for `labelpose cameras` and serial-number lookup.
#pragma once

#include <string>
#include <vector>

namespace labelpose::drivers {

struct CameraInfo {
  std::string id;  ///< Aravis device id (use as cameras.left.id)
  std::string vendor;
  std::string model;
  std::string serial;    ///< use as cameras.left.serial
  std::string address;   ///< GigE: IPv4 address (use as cameras.left.address); USB: bus path
  std::string protocol;  ///< "GigEVision", "USB3Vision", "Fake"
};

/// Runs Aravis device discovery (GigE broadcast on every interface, USB enumeration; about a
/// second) and lists what answered. `include_fake` also enables Aravis's in-process "Fake"
/// interface. Any thread, but not concurrently with another discovery.
std::vector<CameraInfo> list_cameras(bool include_fake = false);

}  // namespace labelpose::drivers
