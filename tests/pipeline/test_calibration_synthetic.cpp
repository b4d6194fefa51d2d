// SPDX-License-Identifier: Apache-2.0
// Stereo calibration on chessboards rendered through a known, distorted rig: recovered
// intrinsics, baseline and rotation against the truth; check-calib on a bumped rig.
#include <catch2/catch.hpp>
#include <opencv2/calib3d.hpp>

#include "pipeline/calib_check.hpp"
#include "pipeline/chessboard_calibration.hpp"
#include "tests/support/chessboard_renderer.hpp"

using labelpose::ChessboardSpec;
using labelpose::RigidTransform;
using labelpose::StereoCalibration;

namespace {

const cv::Size kImage(640, 480);

StereoCalibration true_rig() {
  StereoCalibration c;
  c.M1 = {700, 0, 318.5, 0, 702, 243.2, 0, 0, 1};
  c.M2 = {706, 0, 325.0, 0, 707, 236.8, 0, 0, 1};
  c.D1 = (cv::Mat_<double>(1, 5) << -0.24, 0.09, 0.0008, -0.0005, 0);
  c.D2 = (cv::Mat_<double>(1, 5) << -0.22, 0.07, -0.0004, 0.0006, 0);
  cv::Rodrigues(cv::Vec3d(0.006, -0.035, 0.004), c.R);  // ~2 deg toe-in
  c.T = {-80.0, 0.6, 1.2};
  c.image_width = kImage.width;
  c.image_height = kImage.height;
  return c;
}

RigidTransform pose(double rx_deg, double ry_deg, double rz_deg, const cv::Vec3d& centre,
                    const ChessboardSpec& board) {
  RigidTransform t;
  cv::Rodrigues(cv::Vec3d(rx_deg, ry_deg, rz_deg) * (CV_PI / 180), t.R);
  const cv::Vec3d centre_in_board((board.inner_corners.width - 1) * board.square_mm / 2,
                                  (board.inner_corners.height - 1) * board.square_mm / 2, 0);
  t.t_mm = centre - t.R * centre_in_board;
  return t;
}

// Board centres spread around the rig midline (the right camera sits at x = +80 mm) between
// 470 and 700 mm, tilted up to 35 deg.
std::vector<RigidTransform> board_poses(const ChessboardSpec& board) {
  const double v[][6] = {
      {0, 0, 0, 40, 0, 520},        {25, 0, 5, 40, 0, 560},      {-25, 0, -5, 40, 0, 560},
      {0, 30, 0, 40, 0, 560},       {0, -30, 10, 40, 0, 600},    {20, 20, 0, -40, -50, 620},
      {-20, 20, -8, 120, -50, 620}, {20, -20, 12, -40, 50, 620}, {-20, -20, 0, 120, 50, 620},
      {35, 0, 0, 40, -40, 650},     {0, 35, -15, -10, 30, 680},  {-30, 15, 20, 90, 50, 650},
      {10, -35, 0, 20, -30, 700},   {15, 10, 30, 40, 10, 470},   {-10, -10, -25, 20, 0, 480},
  };
  std::vector<RigidTransform> out;
  for (const auto& p : v) out.push_back(pose(p[0], p[1], p[2], {p[3], p[4], p[5]}, board));
  return out;
}

struct RenderedPairs {
  std::vector<labelpose::PairCorners> pairs;
  double corner_error_rms_px = 0;  // detections against the projected truth
};

RenderedPairs render_and_detect(const StereoCalibration& rig, const ChessboardSpec& board) {
  const labelpose::testing::ChessboardCamera left(rig.M1, rig.D1, kImage),
      right(rig.M2, rig.D2, kImage);
  RigidTransform right_from_left;
  right_from_left.R = rig.R;
  right_from_left.t_mm = rig.T;
  RenderedPairs out;
  double sq = 0;
  int n = 0;
  unsigned seed = 1;
  for (const auto& cam_from_board : board_poses(board)) {
    const auto right_from_board = labelpose::compose(right_from_left, cam_from_board);
    const cv::Mat l = left.render(board, cam_from_board, 1.5, seed++);
    const cv::Mat r = right.render(board, right_from_board, 1.5, seed++);
    auto lc = labelpose::detect_chessboard(l, board.inner_corners, {});
    auto rc = labelpose::detect_chessboard(r, board.inner_corners, {});
    if (!lc || !rc) continue;
    const auto lt = left.project_corners(board, cam_from_board);
    const auto rt = right.project_corners(board, right_from_board);
    for (size_t i = 0; i < lt.size(); ++i) {
      sq += std::pow(cv::norm((*lc)[i] - lt[i]), 2) + std::pow(cv::norm((*rc)[i] - rt[i]), 2);
      n += 2;
    }
    out.pairs.push_back({"pose" + std::to_string(out.pairs.size()), *lc, *rc});
  }
  out.corner_error_rms_px = n ? std::sqrt(sq / n) : 1e9;
  return out;
}

}  // namespace

TEST_CASE("calibration recovers a known distorted rig from rendered chessboards") {
  const ChessboardSpec board{{9, 6}, 20.0};
  const auto truth = true_rig();
  const auto rendered = render_and_detect(truth, board);
  INFO("corner detection error " << rendered.corner_error_rms_px << " px");
  REQUIRE(rendered.pairs.size() >= 13);
  CHECK(rendered.corner_error_rms_px < 0.1);

  const auto report = labelpose::calibrate_stereo_rig(rendered.pairs, kImage, board,
                                                      labelpose::StereoCalibrationOptions{});
  REQUIRE(report.success);
  const auto& c = report.calibration;
  INFO("rms " << report.rms_px << " px, M1 " << c.M1 << " M2 " << c.M2 << " D1 " << c.D1 << " T "
              << c.T);
  CHECK(report.rms_px < 0.15);
  for (auto [est, tru] : {std::pair{c.M1, truth.M1}, std::pair{c.M2, truth.M2}}) {
    CHECK(est(0, 0) == Approx(tru(0, 0)).epsilon(0.003));  // focal lengths to 0.3 %
    CHECK(est(1, 1) == Approx(tru(1, 1)).epsilon(0.003));
    CHECK(std::abs(est(0, 2) - tru(0, 2)) < 1.5);  // principal point to 1.5 px
    CHECK(std::abs(est(1, 2) - tru(1, 2)) < 1.5);
  }
  CHECK(c.D1.at<double>(0) == Approx(truth.D1.at<double>(0)).margin(0.015));
  CHECK(c.D2.at<double>(0) == Approx(truth.D2.at<double>(0)).margin(0.015));
  CHECK(c.baseline_mm() == Approx(truth.baseline_mm()).epsilon(0.003));  // 0.3 %
  CHECK(labelpose::rotation_difference_deg(c.R, truth.R) < 0.08);        // measured 0.047
  CHECK(report.epipolar_mean_px < 0.1);
  for (const auto& v : report.views) CHECK_FALSE(v.outlier);

  // The same calibration passes check-calib on a new pose, and fails once the rig is bumped
  // by 0.3 deg about the vertical axis.
  const labelpose::testing::ChessboardCamera left(truth.M1, truth.D1, kImage),
      right(truth.M2, truth.D2, kImage);
  const auto cam_from_board = pose(10, -15, 5, {30, 10, 580}, board);
  RigidTransform right_from_left{truth.R, truth.T};
  const auto lc = labelpose::detect_chessboard(left.render(board, cam_from_board, 1.5, 99),
                                               board.inner_corners, {});
  const auto rc = labelpose::detect_chessboard(
      right.render(board, labelpose::compose(right_from_left, cam_from_board), 1.5, 100),
      board.inner_corners, {});
  REQUIRE(lc);
  REQUIRE(rc);
  auto good = labelpose::check_calibration(c, board, kImage, *lc, *rc, {});
  REQUIRE(good.ok());
  CHECK(good->pass);
  CHECK(std::abs(good->scale_error_pct) < 0.3);
  auto bumped = c;
  cv::Matx33d bump;
  cv::Rodrigues(cv::Vec3d(0.3 * CV_PI / 180, 0, 0), bump);
  bumped.R = bump * bumped.R;
  auto bad = labelpose::check_calibration(bumped, board, kImage, *lc, *rc, {});
  REQUIRE(bad.ok());
  INFO("bumped epipolar " << bad->epipolar.mean_px << " px");
  CHECK_FALSE(bad->pass);
  CHECK(bad->epipolar.mean_px > 1.0);
}

TEST_CASE("calibration refuses fewer than 3 pairs and wrong corner counts") {
  const ChessboardSpec board{{9, 6}, 20.0};
  std::vector<labelpose::PairCorners> two(2);
  for (auto& p : two) p.left_px = p.right_px = std::vector<cv::Point2f>(54);
  auto r = labelpose::calibrate_stereo_rig(two, kImage, board, {});
  CHECK_FALSE(r.success);
  CHECK_THAT(r.message, Catch::Contains("at least 3"));
  std::vector<labelpose::PairCorners> short_pairs(3);
  for (auto& p : short_pairs) p.left_px = p.right_px = std::vector<cv::Point2f>(10);
  r = labelpose::calibrate_stereo_rig(short_pairs, kImage, board, {});
  CHECK_FALSE(r.success);
  CHECK_THAT(r.message, Catch::Contains("corner count"));
  CHECK_FALSE(ChessboardSpec{{6, 6}, 30}.validate().ok());
  CHECK_FALSE(ChessboardSpec{{9, 6}, 0}.validate().ok());
  CHECK_FALSE(labelpose::parse_board_size("9by6").ok());
  CHECK(labelpose::parse_board_size("9x6").ok());
}
