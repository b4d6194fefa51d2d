// SPDX-License-Identifier: Apache-2.0
// list_cameras(): a snapshot of Aravis's device list.
#include "drivers/camera_discovery.hpp"

#include <arv.h>

namespace labelpose::drivers {

std::vector<CameraInfo> list_cameras(bool include_fake) {
  if (include_fake) arv_enable_interface("Fake");
  arv_update_device_list();
  std::vector<CameraInfo> out;
  const unsigned n = arv_get_n_devices();
  const auto text = [](const char* s) { return std::string(s != nullptr ? s : ""); };
  for (unsigned i = 0; i < n; ++i) {
    out.push_back(CameraInfo{text(arv_get_device_id(i)), text(arv_get_device_vendor(i)),
                             text(arv_get_device_model(i)), text(arv_get_device_serial_nbr(i)),
                             text(arv_get_device_address(i)), text(arv_get_device_protocol(i))});
  }
  return out;
}

}  // namespace labelpose::drivers
