// SPDX-License-Identifier: Apache-2.0
// The robot pose file of `labelpose handeye`: robot_from_flange poses as the controller shows them.
#pragma once

#include <string>
#include <vector>

#include "pipeline/result.hpp"
#include "pipeline/rigid_transform.hpp"

namespace labelpose::config {

/// Reads robot_from_flange poses (base frame, mm) in the format of docs/calibration.md
/// ("The robot pose file"). The error is one line naming the file, the line and the key.
Result<std::vector<RigidTransform>> load_robot_poses(const std::string& path);
/// The same for the file's text; `file_name` is used in messages.
Result<std::vector<RigidTransform>> parse_robot_poses(const std::string& yaml_text,
                                                      const std::string& file_name);

}  // namespace labelpose::config
