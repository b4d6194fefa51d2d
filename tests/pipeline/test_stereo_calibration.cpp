// SPDX-License-Identifier: Apache-2.0
// Loading and validating the stereo calibration file.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "pipeline/stereo_calibration.hpp"

using labelpose::StereoCalibration;

namespace {

StereoCalibration good_calibration() {
  StereoCalibration c;
  c.M1 = {1000, 0, 640, 0, 1000, 480, 0, 0, 1};
  c.M2 = c.M1;
  c.T = {-50, 0, 0};
  c.image_width = 1280;
  c.image_height = 960;
  return c;
}

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("labelpose_test_" + name)).string();
}

std::string write_text(const std::string& name, const std::string& text) {
  const std::string path = temp_path(name);
  std::ofstream(path) << text;
  return path;
}

}  // namespace

TEST_CASE("calibration round-trips through the file format, YAML and JSON, bit for bit") {
  auto c = good_calibration();
  c.D1.at<double>(0) = -0.12;
  c.M2(0, 2) = 641.0 / 3.0;  // a value with no short decimal form
  for (const char* name : {"calib_roundtrip.yaml", "calib_roundtrip.json"}) {
    INFO(name);
    const auto path = temp_path(name);
    REQUIRE(labelpose::save_stereo_calibration(c, path).ok());
    auto loaded = labelpose::load_stereo_calibration(path);
    REQUIRE(loaded.ok());
    CHECK(cv::norm(cv::Mat(loaded->M1), cv::Mat(c.M1), cv::NORM_INF) == 0);
    CHECK(cv::norm(cv::Mat(loaded->M2), cv::Mat(c.M2), cv::NORM_INF) == 0);
    CHECK(cv::norm(loaded->D1, c.D1, cv::NORM_INF) == 0);
    CHECK(cv::norm(loaded->D2, c.D2, cv::NORM_INF) == 0);
    CHECK(cv::norm(cv::Mat(loaded->R), cv::Mat(c.R), cv::NORM_INF) == 0);
    CHECK(cv::norm(cv::Mat(loaded->T), cv::Mat(c.T), cv::NORM_INF) == 0);
    CHECK(loaded->image_width == 1280);
    CHECK(loaded->baseline_mm() == Approx(50));
  }
  // What would be written but not read back is refused before anything is written.
  for (const char* name : {"calib_roundtrip.xml", "calib_roundtrip.YML.GZ"}) {
    const auto path = temp_path(name);
    const auto st = labelpose::save_stereo_calibration(c, path);
    REQUIRE_FALSE(st.ok());
    CHECK(st.error() == path +
                            ": XML and compressed files are not read back (labelposed reads YAML "
                            "or JSON): name it .yaml or .json");
    CHECK_FALSE(std::filesystem::exists(path));
  }
}

TEST_CASE("the fundamental matrix satisfies the epipolar constraint") {
  auto c = good_calibration();
  c.R = {0.9998, 0, 0.0199987, 0, 1, 0, -0.0199987, 0, 0.9998};
  const cv::Vec3d X_left{120, -40, 1500};
  const cv::Vec3d X_right = c.R * X_left + c.T;
  const cv::Vec3d xl = c.M1 * X_left, xr = c.M2 * X_right;
  const cv::Vec3d pl = xl / xl[2], pr = xr / xr[2];
  const double err = pr.dot(c.fundamental() * pl);
  CHECK(std::abs(err) < 1e-9);
}

TEST_CASE("invalid calibrations are rejected with the key at fault") {
  auto c = good_calibration();
  SECTION("zero baseline") {
    c.T = {0, 0, 0};
    auto s = labelpose::validate(c);
    REQUIRE_FALSE(s.ok());
    CHECK_THAT(s.error(), Catch::Contains("T"));
  }
  SECTION("improper rotation") {
    c.R = {1, 0, 0, 0, 1, 0, 0, 0, -1};
    auto s = labelpose::validate(c);
    REQUIRE_FALSE(s.ok());
    CHECK_THAT(s.error(), Catch::StartsWith("R"));
  }
  SECTION("negative focal length") {
    c.M2(1, 1) = -3;
    auto s = labelpose::validate(c);
    REQUIRE_FALSE(s.ok());
    CHECK_THAT(s.error(), Catch::StartsWith("M2"));
  }
  SECTION("non-finite distortion") {
    c.D1.at<double>(2) = std::numeric_limits<double>::quiet_NaN();
    auto s = labelpose::validate(c);
    REQUIRE_FALSE(s.ok());
    CHECK_THAT(s.error(), Catch::StartsWith("D1"));
  }
}

TEST_CASE("calibration files with missing or malformed keys name the key") {
  const auto missing = write_text("calib_missing.yaml",
                                  "%YAML:1.0\nM1: !!opencv-matrix\n   rows: 3\n   cols: 3\n"
                                  "   dt: d\n   data: [1000, 0, 640, 0, 1000, 480, 0, 0, 1]\n");
  auto r = labelpose::load_stereo_calibration(missing);
  REQUIRE_FALSE(r.ok());
  CHECK_THAT(r.error(), Catch::Contains("D1"));
  CHECK_THAT(r.error(), Catch::Contains(missing));

  auto none = labelpose::load_stereo_calibration(temp_path("does_not_exist.yaml"));
  REQUIRE_FALSE(none.ok());
  CHECK_THAT(none.error(), Catch::Contains("not found"));

  const auto garbage = write_text("calib_garbage.yaml", "this is: [not, an opencv file\n");
  auto g = labelpose::load_stereo_calibration(garbage);
  REQUIRE_FALSE(g.ok());
}

TEST_CASE("image size is checked against the calibration") {
  auto c = good_calibration();
  CHECK(labelpose::check_image_size(c, 1280, 960).ok());
  auto s = labelpose::check_image_size(c, 640, 480);
  REQUIRE_FALSE(s.ok());
  CHECK_THAT(s.error(), Catch::Contains("640x480"));
}
