// SPDX-License-Identifier: Apache-2.0
// `labelpose handeye`: robot_from_cam for the eye-to-hand rig from board pairs and robot poses.
#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "pipeline/calib_check.hpp"
#include "pipeline/calib_pairs.hpp"
#include "pipeline/hand_eye.hpp"
#include "pipeline/rigid_transform.hpp"
#include "pipeline/rotation_conventions.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "tools/commands.hpp"

namespace labelpose::tools {
namespace {

constexpr const char* kUsage =
    "usage: labelpose handeye --calib CALIB.yaml --poses ROBOT_POSES.yaml --left 'GLOB'\n"
    "                         --right 'GLOB' --board COLSxROWS --square-mm S --out ROBOT.yaml\n"
    "                         [--method shah|li]\n"
    "  Eye-to-hand: cameras fixed, board on the flange. The i-th pose of ROBOT_POSES.yaml goes "
    "with\n"
    "  the i-th pair in sorted glob order (see docs/calibration.md for the file format).\n"
    "  Exit: 0 solved, 2 bad input or unsolvable.\n";

int fail(const std::string& message) {
  std::fprintf(stderr, "labelpose handeye: %s\n", message.c_str());
  return 2;
}

std::string where(const std::string& path, const YAML::Node& n) {
  return path + ":" + std::to_string(n.Mark().line + 1);
}

double number(const std::string& path, const YAML::Node& map, const char* key) {
  const YAML::Node v = map[key];
  if (!v) throw std::runtime_error(where(path, map) + ": pose lacks key '" + key + "'");
  try {
    return v.as<double>();
  } catch (const YAML::Exception&) {
    throw std::runtime_error(where(path, v) + ": " + key + ": expected a number");
  }
}

// Reads robot_from_flange poses. Throws std::runtime_error naming file, line and key; this is
// configuration loading, where the project uses exceptions.
std::vector<RigidTransform> load_poses(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) throw std::runtime_error(path + ": not found");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (!root.IsMap()) throw std::runtime_error(path + ": expected a map with convention and poses");
  const YAML::Node conv = root["convention"];
  if (!conv) throw std::runtime_error(path + ": missing key 'convention'");
  const std::string conv_name = conv.as<std::string>();
  const bool matrix_only = conv_name == "matrix";
  RotationConvention convention = RotationConvention::kKukaABC;
  if (!matrix_only) {
    auto c = parse_rotation_convention(conv_name);
    if (!c)
      throw std::runtime_error(where(path, conv) + ": convention: " + c.error() + " or matrix");
    convention = *c;
  }
  if (root["units"] && root["units"].as<std::string>() != "mm") {
    throw std::runtime_error(where(path, root["units"]) + ": units: only mm is supported");
  }
  const YAML::Node poses = root["poses"];
  if (!poses || !poses.IsSequence() || poses.size() == 0) {
    throw std::runtime_error(path + ": 'poses' must be a non-empty list");
  }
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
    if (!p.IsMap()) throw std::runtime_error(where(path, p) + ": a pose must be a map");
    if (const YAML::Node m = p["matrix"]) {
      if (!m.IsSequence() || m.size() != 16) {
        throw std::runtime_error(where(path, m) + ": matrix: expected 16 numbers (row-major 4x4)");
      }
      cv::Matx44d h;
      for (int i = 0; i < 16; ++i) {
        try {
          h.val[i] = m[static_cast<size_t>(i)].as<double>();
        } catch (const YAML::Exception&) {
          throw std::runtime_error(where(path, m) + ": matrix: element " + std::to_string(i) +
                                   " is not a number");
        }
      }
      auto t = rigid_transform_from_matrix(h);
      if (!t) throw std::runtime_error(where(path, m) + ": matrix: " + t.error());
      out.push_back(*t);
      continue;
    }
    if (matrix_only) throw std::runtime_error(where(path, p) + ": pose lacks key 'matrix'");
    RigidTransform t;
    t.t_mm = {number(path, p, "x"), number(path, p, "y"), number(path, p, "z")};
    std::vector<double> values;
    for (int i = 0; i < value_count(convention); ++i) values.push_back(number(path, p, keys[i]));
    auto R = convention_to_rotation(values, convention);
    if (!R) throw std::runtime_error(where(path, p) + ": " + R.error());
    t.R = *R;
    out.push_back(t);
  }
  return out;
}

}  // namespace

int handeye_command(const Args& args) {
  std::string calib_path, poses_path, left_glob, right_glob, board_text, square_text, out_path;
  HandEyeOptions options;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& k = args[i];
    if (k == "--help" || k == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (i + 1 >= args.size()) {
      std::fputs(kUsage, stderr);
      return fail(k.rfind("--", 0) == 0 ? k + ": missing value"
                                        : "unexpected argument '" + k + "'");
    }
    const std::string& v = args[++i];
    if (k == "--calib") {
      calib_path = v;
    } else if (k == "--poses") {
      poses_path = v;
    } else if (k == "--left") {
      left_glob = v;
    } else if (k == "--right") {
      right_glob = v;
    } else if (k == "--board") {
      board_text = v;
    } else if (k == "--square-mm") {
      square_text = v;
    } else if (k == "--out") {
      out_path = v;
    } else if (k == "--method") {
      if (v == "shah") {
        options.method = HandEyeOptions::Method::kShah;
      } else if (v == "li") {
        options.method = HandEyeOptions::Method::kLi;
      } else {
        return fail("--method: expected shah or li, got '" + v + "'");
      }
    } else {
      std::fputs(kUsage, stderr);
      return fail("unknown option '" + k + "'");
    }
  }
  for (auto [name, v] : {std::pair<const char*, const std::string*>{"--calib", &calib_path},
                         {"--poses", &poses_path},
                         {"--left", &left_glob},
                         {"--right", &right_glob},
                         {"--board", &board_text},
                         {"--square-mm", &square_text},
                         {"--out", &out_path}}) {
    if (v->empty()) {
      std::fputs(kUsage, stderr);
      return fail(std::string("missing ") + name);
    }
  }
  auto size = parse_board_size(board_text);
  if (!size) return fail(size.error());
  ChessboardSpec board{*size, 0};
  try {
    board.square_mm = std::stod(square_text);
  } catch (const std::exception&) {
    return fail("--square-mm: expected a number of millimetres, got '" + square_text + "'");
  }
  if (auto s = board.validate(); !s) return fail(s.error());
  auto calib = load_stereo_calibration(calib_path);
  if (!calib) return fail(calib.error());
  std::vector<RigidTransform> poses;
  try {
    poses = load_poses(poses_path);
  } catch (const std::exception& e) {
    return fail(e.what());
  }

  auto pairs =
      find_board_pairs(left_glob, right_glob, *size, {}, [](int i, int n, const BoardPair& p) {
        std::printf("[%d/%d] %s: %s\n", i + 1, n, p.corners.name.c_str(),
                    p.found ? "board found" : ("skipped, " + p.skipped_reason).c_str());
        std::fflush(stdout);
      });
  if (!pairs) return fail(pairs.error());
  if (pairs->pairs.size() != poses.size()) {
    return fail(poses_path + " lists " + std::to_string(poses.size()) +
                " poses but the globs give " + std::to_string(pairs->pairs.size()) +
                " image pairs");
  }
  if (auto s = check_image_size(*calib, pairs->image_size.width, pairs->image_size.height); !s) {
    return fail(s.error());
  }
  std::vector<HandEyeObservation> obs;
  for (size_t i = 0; i < poses.size(); ++i) {
    const auto& p = pairs->pairs[i];
    if (!p.found) continue;
    auto tri = triangulate_board(*calib, board, p.corners.left_px, p.corners.right_px);
    if (!tri) return fail(p.left_path + ": " + tri.error());
    obs.push_back({p.corners.name, poses[i], tri->cam_from_board});
  }
  if (obs.empty()) return fail("no " + board_text + " chessboard found in any pair");
  options.residual_point_in_board_mm = {(size->width - 1) * board.square_mm / 2,
                                        (size->height - 1) * board.square_mm / 2, 0};
  auto result = solve_eye_to_hand(obs, options);
  if (!result.success) return fail(result.message);
  result.report.calibration_file = calib_path;

  std::printf("%-16s %10s %10s\n", "pose", "resid_mm", "resid_deg");
  for (const auto& r : result.residuals) {
    std::printf("%-16s %10.3f %10.4f\n", r.name.c_str(), r.translation_mm, r.rotation_deg);
  }
  const auto& rep = result.report;
  std::printf("poses used %d of %zu; rotation spread %.1f deg\n", rep.poses_used, poses.size(),
              result.rotation_spread_deg);
  std::printf(
      "residual at the board centre: rms %.3f mm (max %.3f), rotation rms %.4f deg (max "
      "%.4f)\n",
      rep.residual_translation_rms_mm, rep.residual_translation_max_mm,
      rep.residual_rotation_rms_deg, rep.residual_rotation_max_deg);
  const auto& t = result.robot_from_cam;
  const auto abc = rotation_to_convention(t.R, RotationConvention::kKukaABC);
  std::printf("robot_from_cam: t = [%.2f %.2f %.2f] mm, KUKA ABC = [%.3f %.3f %.3f] deg\n",
              t.t_mm[0], t.t_mm[1], t.t_mm[2], abc[0], abc[1], abc[2]);
  if (result.rotation_spread_deg < 30) {
    std::printf(
        "warning: the poses rotate only %.1f deg; tilt the flange more (>= 30 deg) for a "
        "well-conditioned solve\n",
        result.rotation_spread_deg);
  }
  if (auto s = save_robot_from_cam(result.robot_from_cam, result.report, out_path); !s) {
    return fail(s.error());
  }
  std::printf("wrote %s\n", out_path.c_str());
  return 0;
}

}  // namespace labelpose::tools
