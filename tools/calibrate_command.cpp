// SPDX-License-Identifier: Apache-2.0
// `labelpose calibrate`: stereo calibration from chessboard pairs, with a report and annotated
// pairs.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>

#include "drivers/image_codecs.hpp"
#include "pipeline/calib_pairs.hpp"
#include "pipeline/chessboard_calibration.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "pipeline/storage_file.hpp"
#include "tools/commands.hpp"

namespace labelpose::tools {
namespace {

constexpr const char* kUsage =
    "usage: labelpose calibrate --board COLSxROWS --square-mm S --left 'GLOB' --right 'GLOB'\n"
    "                           --out CALIB.yaml [--report REPORT.json] [--annotate DIR]\n"
    "                           [--drop-outliers] [--distortion "
    "k1k2|k1k2p1p2|k1k2p1p2k3|rational]\n"
    "                           [--fix-intrinsics] [--subpix-window N] [--sector-based]\n"
    "  COLSxROWS counts inner corners. Pairs are formed from the two globs in sorted order.\n"
    "  Exit: 0 calibrated, 2 bad input or calibration impossible.\n";

struct CalibrateArgs {
  cv::Size board;
  double square_mm = 0;
  std::string left, right, out, report, annotate;
  StereoCalibrationOptions solve;
  CornerDetectionOptions detection;
};

int fail(const std::string& message) {
  std::fprintf(stderr, "labelpose calibrate: %s\n", message.c_str());
  return 2;
}

// Returns the parsed arguments or the error message (empty for --help).
Result<CalibrateArgs> parse(const Args& args) {
  CalibrateArgs a;
  std::string board_text, square_text;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& k = args[i];
    auto value = [&]() -> std::optional<std::string> {
      if (i + 1 >= args.size()) return std::nullopt;
      return args[++i];
    };
    auto need = [&](std::string& dst) -> bool {
      auto v = value();
      if (!v) return false;
      dst = *v;
      return true;
    };
    bool ok = true;
    if (k == "--help" || k == "-h") return Error{""};
    if (k == "--board") {
      ok = need(board_text);
    } else if (k == "--square-mm") {
      ok = need(square_text);
    } else if (k == "--left") {
      ok = need(a.left);
    } else if (k == "--right") {
      ok = need(a.right);
    } else if (k == "--out") {
      ok = need(a.out);
    } else if (k == "--report") {
      ok = need(a.report);
    } else if (k == "--annotate") {
      ok = need(a.annotate);
    } else if (k == "--drop-outliers") {
      a.solve.drop_outliers = true;
    } else if (k == "--fix-intrinsics") {
      a.solve.joint_refinement = false;
    } else if (k == "--sector-based") {
      a.detection.use_sector_based = true;
    } else if (k == "--distortion") {
      std::string m;
      ok = need(m);
      if (ok) {
        auto d = parse_distortion_model(m);
        if (!d) return Error{d.error()};
        a.solve.distortion = *d;
      }
    } else if (k == "--subpix-window") {
      std::string w;
      ok = need(w);
      try {
        a.detection.subpix_half_window_px = ok ? std::stoi(w) : 0;
      } catch (const std::exception&) {
        return Error{"--subpix-window: expected an integer, got '" + w + "'"};
      }
    } else {
      return Error{"unknown option '" + k + "'"};
    }
    if (!ok) return Error{k + ": missing value"};
  }
  for (auto [name, v] : {std::pair<const char*, const std::string*>{"--board", &board_text},
                         {"--square-mm", &square_text},
                         {"--left", &a.left},
                         {"--right", &a.right},
                         {"--out", &a.out}}) {
    if (v->empty()) return Error{std::string("missing ") + name};
  }
  if (auto st = check_storage_path(a.out); !st) return Error{"--out " + st.error()};
  auto b = parse_board_size(board_text);
  if (!b) return Error{b.error()};
  a.board = *b;
  try {
    size_t used = 0;
    a.square_mm = std::stod(square_text, &used);
    if (used != square_text.size()) throw std::invalid_argument("trailing");
  } catch (const std::exception&) {
    return Error{"--square-mm: expected a number of millimetres, got '" + square_text + "'"};
  }
  if (auto s = a.detection.validate(); !s) return Error{s.error()};
  if (auto s = a.solve.validate(); !s) return Error{s.error()};
  return a;
}

// Top row: the pair with detected corners. Bottom row: the rectified pair with horizontal
// epipolar lines; a good calibration puts each corner on the same line in both images. Empty,
// with the reason in `why`, when an image cannot be read again.
cv::Mat annotate_pair(const BoardPair& p, const cv::Size& board, const cv::Mat& map1x,
                      const cv::Mat& map1y, const cv::Mat& map2x, const cv::Mat& map2y,
                      std::string& why) {
  cv::Mat left = drivers::read_image_file(p.left_path, cv::IMREAD_COLOR, why);
  if (left.empty()) {
    why = p.left_path + ": " + why;
    return {};
  }
  cv::Mat right = drivers::read_image_file(p.right_path, cv::IMREAD_COLOR, why);
  if (right.empty()) {
    why = p.right_path + ": " + why;
    return {};
  }
  cv::Mat rect_left, rect_right;
  cv::remap(left, rect_left, map1x, map1y, cv::INTER_LINEAR);
  cv::remap(right, rect_right, map2x, map2y, cv::INTER_LINEAR);
  cv::drawChessboardCorners(left, board, p.corners.left_px, true);
  cv::drawChessboardCorners(right, board, p.corners.right_px, true);
  cv::Mat top, bottom, out;
  cv::hconcat(left, right, top);
  cv::hconcat(rect_left, rect_right, bottom);
  for (int y = 16; y < bottom.rows; y += 32) {
    cv::line(bottom, {0, y}, {bottom.cols - 1, y}, cv::Scalar(0, 200, 0), 1, cv::LINE_AA);
  }
  cv::vconcat(top, bottom, out);
  return out;
}

nlohmann::json to_json(const StereoCalibrationReport& r, const BoardPairs& pairs,
                       const CalibrateArgs& a) {
  nlohmann::json j;
  j["success"] = r.success;
  j["board"] = {{"cols", a.board.width}, {"rows", a.board.height}, {"square_mm", a.square_mm}};
  j["image_size"] = {pairs.image_size.width, pairs.image_size.height};
  j["distortion_model"] = to_string(a.solve.distortion);
  j["pairs_total"] = pairs.pairs.size();
  j["pairs_used"] = r.pairs_used;
  j["rms_px"] = r.rms_px;
  j["mono_rms_left_px"] = r.mono_rms_left_px;
  j["mono_rms_right_px"] = r.mono_rms_right_px;
  j["epipolar_mean_px"] = r.epipolar_mean_px;
  j["rectified_row_mean_px"] = r.rectified_row_mean_px;
  j["baseline_mm"] = r.baseline_mm;
  j["baseline_squares"] = r.baseline_squares;
  j["skipped"] = nlohmann::json::array();
  for (const auto& p : pairs.pairs) {
    if (!p.found) {
      j["skipped"].push_back(
          {{"left", p.left_path}, {"right", p.right_path}, {"reason", p.skipped_reason}});
    }
  }
  j["views"] = nlohmann::json::array();
  for (const auto& v : r.views) {
    j["views"].push_back({{"name", v.name},
                          {"rms_px", v.rms_px},
                          {"rms_left_px", v.rms_left_px},
                          {"rms_right_px", v.rms_right_px},
                          {"epipolar_px", v.epipolar_px},
                          {"outlier", v.outlier},
                          {"dropped", v.dropped}});
  }
  return j;
}

}  // namespace

int calibrate_command(const Args& args) {
  auto parsed = parse(args);
  if (!parsed) {
    if (parsed.error().empty()) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    std::fputs(kUsage, stderr);
    return fail(parsed.error());
  }
  const CalibrateArgs& a = *parsed;
  ChessboardSpec board{a.board, a.square_mm};
  if (auto s = board.validate(); !s) return fail(s.error());

  auto pairs = find_board_pairs(
      a.left, a.right, a.board, a.detection,
      [](int i, int n, const BoardPair& p) {
        std::printf("[%d/%d] %s + %s: %s\n", i + 1, n,
                    std::filesystem::path(p.left_path).filename().c_str(),
                    std::filesystem::path(p.right_path).filename().c_str(),
                    p.found ? "board found" : ("skipped, " + p.skipped_reason).c_str());
        std::fflush(stdout);
      },
      read_gray_image);
  if (!pairs) return fail(pairs.error());
  const int found = pairs->found_count();
  if (found == 0) {
    return fail("no " + std::to_string(a.board.width) + "x" + std::to_string(a.board.height) +
                " chessboard found in any of the " + std::to_string(pairs->pairs.size()) +
                " pairs (check --board: it counts inner corners)");
  }
  if (found < a.solve.min_pairs) {
    return fail("only " + std::to_string(found) + " of " + std::to_string(pairs->pairs.size()) +
                " pairs show the board in both images; at least " +
                std::to_string(a.solve.min_pairs) + " are needed");
  }
  std::printf("calibrating from %d of %zu pairs (%s distortion)...\n", found, pairs->pairs.size(),
              to_string(a.solve.distortion));
  std::fflush(stdout);
  const auto report =
      calibrate_stereo_rig(pairs->found_corners(), pairs->image_size, board, a.solve);
  if (!report.success) return fail(report.message);
  if (auto s = save_stereo_calibration(report.calibration, a.out); !s) return fail(s.error());

  std::printf("%-16s %8s %8s %8s %10s\n", "view", "rms_px", "left", "right", "epipolar");
  for (const auto& v : report.views) {
    std::printf("%-16s %8.3f %8.3f %8.3f %10.3f%s\n", v.name.c_str(), v.rms_px, v.rms_left_px,
                v.rms_right_px, v.epipolar_px,
                v.dropped ? "  outlier, dropped" : (v.outlier ? "  OUTLIER" : ""));
  }
  for (const auto& p : pairs->pairs) {
    if (!p.found) std::printf("skipped %s: %s\n", p.corners.name.c_str(), p.skipped_reason.c_str());
  }
  std::printf("pairs used %d, skipped %zu\n", report.pairs_used,
              pairs->pairs.size() - static_cast<size_t>(found));
  std::printf("RMS reprojection error %.3f px (left alone %.3f, right alone %.3f)\n", report.rms_px,
              report.mono_rms_left_px, report.mono_rms_right_px);
  std::printf("mean symmetric epipolar distance %.3f px; after rectification mean |dy| %.3f px\n",
              report.epipolar_mean_px, report.rectified_row_mean_px);
  std::printf("baseline %.2f mm (%.3f squares)\n", report.baseline_mm, report.baseline_squares);
  int outliers = 0;
  for (const auto& v : report.views) outliers += v.outlier && !v.dropped;
  if (outliers > 0) {
    std::printf("%d outlier view(s): rerun with --drop-outliers to recalibrate without them\n",
                outliers);
  }
  std::printf("wrote %s\n", a.out.c_str());

  if (!a.report.empty()) {
    std::ofstream f(a.report);
    if (!f) return fail(a.report + ": cannot open for writing");
    f << to_json(report, *pairs, a).dump(2) << "\n";
    if (!f) return fail(a.report + ": write failed");
    std::printf("wrote %s\n", a.report.c_str());
  }
  if (!a.annotate.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.annotate, ec);
    if (ec) return fail(a.annotate + ": cannot create directory: " + ec.message());
    const auto& c = report.calibration;
    cv::Mat R1, R2, P1, P2, Q, m1x, m1y, m2x, m2y;
    cv::stereoRectify(c.M1, c.D1, c.M2, c.D2, pairs->image_size, c.R, c.T, R1, R2, P1, P2, Q,
                      cv::CALIB_ZERO_DISPARITY, 0);
    cv::initUndistortRectifyMap(c.M1, c.D1, R1, P1, pairs->image_size, CV_32FC1, m1x, m1y);
    cv::initUndistortRectifyMap(c.M2, c.D2, R2, P2, pairs->image_size, CV_32FC1, m2x, m2y);
    for (const auto& p : pairs->pairs) {
      if (!p.found) continue;
      const auto path = (std::filesystem::path(a.annotate) /
                         (std::filesystem::path(p.left_path).stem().string() + "_pair.jpg"))
                            .string();
      std::string why;
      const cv::Mat annotated = annotate_pair(p, a.board, m1x, m1y, m2x, m2y, why);
      if (annotated.empty()) return fail(why);
      if (!drivers::write_image_file(path, annotated, why)) {
        return fail(why + " (annotated image)");
      }
    }
    std::printf("wrote annotated pairs to %s\n", a.annotate.c_str());
  }
  return 0;
}

}  // namespace labelpose::tools
