// SPDX-License-Identifier: Apache-2.0
// `labelpose cameras`: list the cameras Aravis sees, with the values to put in the config.
#include <cstdio>
#include <string>

#include "drivers/camera_discovery.hpp"
#include "tools/commands.hpp"

namespace labelpose::tools {

int cameras_command(const Args& args) {
  bool include_fake = false;
  for (const auto& a : args) {
    if (a == "--help" || a == "-h") {
      std::printf(
          "usage: labelpose cameras [--fake]\n"
          "  Lists the GigE Vision and USB3 Vision cameras Aravis discovers: use the id, serial\n"
          "  or address column as cameras.left/right.{id|serial|address}. --fake also lists\n"
          "  Aravis's in-process fake camera.\n");
      return 0;
    }
    if (a == "--fake") {
      include_fake = true;
    } else {
      std::fprintf(stderr, "labelpose cameras: unexpected argument '%s'\n", a.c_str());
      return 2;
    }
  }
  const auto cameras = drivers::list_cameras(include_fake);
  if (cameras.empty()) {
    std::printf(
        "no cameras found (GigE: same subnet as a host interface? firewall open for UDP "
        "3956? USB: udev permissions?)\n");
    return 1;
  }
  std::printf("%-32s %-16s %-20s %-16s %-18s %s\n", "id", "vendor", "model", "serial", "address",
              "protocol");
  for (const auto& c : cameras) {
    std::printf("%-32s %-16s %-20s %-16s %-18s %s\n", c.id.c_str(), c.vendor.c_str(),
                c.model.c_str(), c.serial.c_str(), c.address.c_str(), c.protocol.c_str());
  }
  return 0;
}

}  // namespace labelpose::tools
