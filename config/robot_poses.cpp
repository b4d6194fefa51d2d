// SPDX-License-Identifier: Apache-2.0
// Parsing the robot pose file: one convention for the whole file, a pose per list entry.
#include "config/robot_poses.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "pipeline/rotation_conventions.hpp"

namespace labelpose::config {
namespace {

// Loading a file is where the project uses exceptions; they end at parse_robot_poses.
struct PoseError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string where(const std::string& path, const YAML::Node& n) {
  return path + ":" + std::to_string(n.Mark().line + 1);
}

std::string scalar(const std::string& path, const YAML::Node& n, const char* key) {
  if (!n.IsScalar()) throw PoseError(where(path, n) + ": " + key + ": expected a word");
  return n.Scalar();
}

double number(const std::string& path, const YAML::Node& map, const char* key) {
  const YAML::Node v = map[key];
  if (!v) throw PoseError(where(path, map) + ": pose lacks key '" + key + "'");
  double value = 0;
  try {
    value = v.as<double>();
  } catch (const YAML::Exception&) {
    throw PoseError(where(path, v) + ": " + key + ": expected a number");
  }
  // YAML spells NaN and infinity as .nan and .inf; a pose holding one would poison the solve
  // (found by tests/fuzz/fuzz_robot_poses).
  if (!std::isfinite(value))
    throw PoseError(where(path, v) + ": " + key + ": expected a finite number, not " + v.Scalar());
  return value;
}

std::vector<RigidTransform> decode_poses(const std::string& path, const YAML::Node& root) {
  if (!root.IsMap()) throw PoseError(path + ": expected a map with convention and poses");
  const YAML::Node conv = root["convention"];
  if (!conv) throw PoseError(path + ": missing key 'convention'");
  const std::string conv_name = scalar(path, conv, "convention");
  const bool matrix_only = conv_name == "matrix";
  RotationConvention convention = RotationConvention::kKukaABC;
  if (!matrix_only) {
    auto c = parse_rotation_convention(conv_name);
    if (!c) throw PoseError(where(path, conv) + ": convention: " + c.error() + " or matrix");
    convention = *c;
  }
  if (const YAML::Node units = root["units"]; units && scalar(path, units, "units") != "mm")
    throw PoseError(where(path, units) + ": units: only mm is supported");
  const YAML::Node poses = root["poses"];
  if (!poses || !poses.IsSequence() || poses.size() == 0)
    throw PoseError(path + ": 'poses' must be a non-empty list");
  const char* keys[4] = {};
  switch (convention) {
    case RotationConvention::kKukaABC:
      keys[0] = "a", keys[1] = "b", keys[2] = "c";
      break;
    case RotationConvention::kFanucWPR:
      keys[0] = "w", keys[1] = "p", keys[2] = "r";
      break;
    case RotationConvention::kQuaternion:
      keys[0] = "qw", keys[1] = "qx", keys[2] = "qy", keys[3] = "qz";
      break;
    case RotationConvention::kRotationVector:
      keys[0] = "rx", keys[1] = "ry", keys[2] = "rz";
      break;
  }
  std::vector<RigidTransform> out;
  for (const YAML::Node& p : poses) {
    if (!p.IsMap()) throw PoseError(where(path, p) + ": a pose must be a map");
    if (const YAML::Node m = p["matrix"]) {
      if (!m.IsSequence() || m.size() != 16)
        throw PoseError(where(path, m) + ": matrix: expected 16 numbers (row-major 4x4)");
      cv::Matx44d h;
      for (int i = 0; i < 16; ++i) {
        try {
          h.val[i] = m[static_cast<std::size_t>(i)].as<double>();
        } catch (const YAML::Exception&) {
          throw PoseError(where(path, m) + ": matrix: element " + std::to_string(i) +
                          " is not a number");
        }
      }
      auto t = rigid_transform_from_matrix(h);
      if (!t) throw PoseError(where(path, m) + ": matrix: " + t.error());
      out.push_back(*t);
      continue;
    }
    if (matrix_only) throw PoseError(where(path, p) + ": pose lacks key 'matrix'");
    RigidTransform t;
    t.t_mm = {number(path, p, "x"), number(path, p, "y"), number(path, p, "z")};
    std::vector<double> values;
    for (int i = 0; i < value_count(convention); ++i) values.push_back(number(path, p, keys[i]));
    auto R = convention_to_rotation(values, convention);
    if (!R) throw PoseError(where(path, p) + ": " + R.error());
    t.R = *R;
    out.push_back(t);
  }
  return out;
}

}  // namespace

Result<std::vector<RigidTransform>> parse_robot_poses(const std::string& yaml_text,
                                                      const std::string& file_name) {
  try {
    return decode_poses(file_name, YAML::Load(yaml_text));
  } catch (const PoseError& e) {
    return Error{e.what()};
  } catch (const YAML::Exception& e) {
    return Error{file_name + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg};
  }
}

Result<std::vector<RigidTransform>> load_robot_poses(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return Error{path + ": not found"};
  std::ifstream in(path);
  if (!in) return Error{path + ": cannot read the robot pose file"};
  std::ostringstream text;
  text << in.rdbuf();
  return parse_robot_poses(text.str(), path);
}

}  // namespace labelpose::config
