// SPDX-License-Identifier: Apache-2.0
// `labelpose check-calib`: is this calibration still good? One new board pair decides.
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "drivers/image_file.hpp"
#include "pipeline/calib_check.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "tools/commands.hpp"

namespace labelpose::tools {
namespace {

constexpr const char* kUsage =
    "usage: labelpose check-calib --calib CALIB.yaml --left L.png --right R.png --board COLSxROWS\n"
    "                             --square-mm S [--max-epipolar-px 0.5] [--max-scale-error-pct "
    "0.5]\n"
    "  Exit: 0 calibration holds, 1 it does not (recalibrate), 2 bad input.\n";

int fail(const std::string& message) {
  std::fprintf(stderr, "labelpose check-calib: %s\n", message.c_str());
  return 2;
}

bool parse_double(const std::string& text, double& out) {
  try {
    size_t used = 0;
    out = std::stod(text, &used);
    return used == text.size();
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

int check_calib_command(const Args& args) {
  std::string calib_path, left_path, right_path, board_text, square_text;
  CalibrationCheckOptions options;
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
    } else if (k == "--left") {
      left_path = v;
    } else if (k == "--right") {
      right_path = v;
    } else if (k == "--board") {
      board_text = v;
    } else if (k == "--square-mm") {
      square_text = v;
    } else if (k == "--max-epipolar-px") {
      if (!parse_double(v, options.max_epipolar_px)) return fail(k + ": expected a number");
    } else if (k == "--max-scale-error-pct") {
      if (!parse_double(v, options.max_scale_error_pct)) return fail(k + ": expected a number");
    } else {
      std::fputs(kUsage, stderr);
      return fail("unknown option '" + k + "'");
    }
  }
  for (auto [name, v] : {std::pair<const char*, const std::string*>{"--calib", &calib_path},
                         {"--left", &left_path},
                         {"--right", &right_path},
                         {"--board", &board_text},
                         {"--square-mm", &square_text}}) {
    if (v->empty()) {
      std::fputs(kUsage, stderr);
      return fail(std::string("missing ") + name);
    }
  }
  auto size = parse_board_size(board_text);
  if (!size) return fail(size.error());
  ChessboardSpec board{*size, 0};
  if (!parse_double(square_text, board.square_mm)) {
    return fail("--square-mm: expected a number of millimetres, got '" + square_text + "'");
  }
  if (auto s = board.validate(); !s) return fail(s.error());
  if (auto s = options.validate(); !s) return fail(s.error());

  auto calib = load_stereo_calibration(calib_path);
  if (!calib) return fail(calib.error());
  const drivers::ImageFilePair images =
      drivers::read_image_file_pair(left_path, right_path, cv::IMREAD_GRAYSCALE);
  if (images.left.empty()) return fail(left_path + ": cannot read image: " + images.left_why);
  if (images.right.empty()) return fail(right_path + ": cannot read image: " + images.right_why);
  const cv::Mat& left = images.left;
  const cv::Mat& right = images.right;
  if (left.size() != right.size()) {
    return fail(right_path + ": image size differs from " + left_path);
  }
  if (auto s = check_image_size(*calib, left.cols, left.rows); !s) {
    return fail(left_path + ": " + s.error());
  }
  const CornerDetectionOptions detection;
  auto l = detect_chessboard(left, *size, detection);
  if (!l) return fail(left_path + ": no " + board_text + " chessboard found");
  auto r = detect_chessboard(right, *size, detection);
  if (!r) return fail(right_path + ": no " + board_text + " chessboard found");

  auto check = check_calibration(*calib, board, left.size(), *l, *r, options);
  if (!check) return fail(check.error());
  const auto& c = *check;
  std::printf("epipolar distance mean %.3f px, max %.3f px (limit %.3f)\n", c.epipolar.mean_px,
              c.epipolar.max_px, options.max_epipolar_px);
  std::printf("rectified rows mean |dy| %.3f px\n", c.rectified_row_px);
  std::printf("square size %.3f mm +- %.3f (nominal %.3f): scale error %+.3f %% (limit %.3f %%)\n",
              c.board.square_mean_mm, c.board.square_std_mm, board.square_mm, c.scale_error_pct,
              options.max_scale_error_pct);
  std::printf("board at %.1f mm, flatness/fit rms %.3f mm\n", c.board.distance_mm,
              c.board.fit_rms_mm);
  std::printf("%s\n", c.pass ? "calibration OK"
                             : "calibration FAILED the check: recalibrate the rig "
                               "(labelpose calibrate)");
  return c.pass ? 0 : 1;
}

}  // namespace labelpose::tools
