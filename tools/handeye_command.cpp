// SPDX-License-Identifier: Apache-2.0
// `labelpose handeye`: robot_from_cam for the eye-to-hand rig from board pairs and robot poses.
#include <cstdio>
#include <string>

#include "config/robot_poses.hpp"
#include "pipeline/calib_check.hpp"
#include "pipeline/calib_pairs.hpp"
#include "pipeline/hand_eye.hpp"
#include "pipeline/rigid_transform.hpp"
#include "pipeline/rotation_conventions.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "pipeline/storage_file.hpp"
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
  if (auto st = check_storage_path(out_path); !st) return fail("--out " + st.error());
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
  auto loaded_poses = config::load_robot_poses(poses_path);
  if (!loaded_poses) return fail(loaded_poses.error());
  const std::vector<RigidTransform>& poses = *loaded_poses;

  auto pairs = find_board_pairs(
      left_glob, right_glob, *size, {},
      [](int i, int n, const BoardPair& p) {
        std::printf("[%d/%d] %s: %s\n", i + 1, n, p.corners.name.c_str(),
                    p.found ? "board found" : ("skipped, " + p.skipped_reason).c_str());
        std::fflush(stdout);
      },
      read_gray_image);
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
