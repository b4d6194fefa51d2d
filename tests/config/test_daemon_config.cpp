// SPDX-License-Identifier: Apache-2.0
// labelposed.yaml onto DaemonConfig: the fixed keys, every module's structs, recipes, errors.
#include <catch2/catch.hpp>
#include <fstream>

#include "config/daemon_config.hpp"
#include "config_error.hpp"

using labelpose::config::load_config;
using labelpose::config::parse_config;
using labelpose::test::config_error_of;

namespace {

const char* kFiles =
    "calibration: data/sample/calib.yaml\n"
    "cameras:\n"
    "  driver: files\n"
    "  left:  {glob: \"data/sample/*/left.png\"}\n"
    "  right: {glob: \"data/sample/*/right.png\"}\n";

}  // namespace

TEST_CASE("the issue's fixed keys land in the option structs", "[config]") {
  const auto r = parse_config(std::string(kFiles) +
                                  "pipeline:\n"
                                  "  best_label: nearest\n"
                                  "  matching: {max_rotation_deg: 15}\n"
                                  "  up_axis: [0, 0, -1]\n"
                                  "modbus:\n"
                                  "  listen: 127.0.0.1\n"
                                  "  port: 15020\n"
                                  "  word_order: little\n"
                                  "  rotation: fanuc_wpr\n"
                                  "  allow: [127.0.0.1]\n"
                                  "output:\n"
                                  "  frame: camera\n"
                                  "  journal: /tmp/j.jsonl\n",
                              "labelposed.yaml");
  REQUIRE(r.ok());
  const auto& c = *r;
  CHECK(c.calibration == "data/sample/calib.yaml");
  CHECK(c.cameras.driver == "files");
  CHECK(c.cameras.files.left.glob == "data/sample/*/left.png");
  CHECK(c.cameras.files.right.glob == "data/sample/*/right.png");
  CHECK(c.pipeline.best_label == labelpose::BestLabelStrategy::nearest);
  CHECK(c.pipeline.matching.max_rotation_deg == Approx(15));
  CHECK(c.pipeline.matching.ratio == Approx(labelpose::MatchingOptions{}.ratio));
  CHECK(c.pipeline.up_axis[2] == Approx(-1));
  CHECK(c.modbus.listen == "127.0.0.1");
  CHECK(c.modbus.port == 15020);
  CHECK(c.modbus.word_order == labelpose::protocol::WordOrder::kLittle);
  CHECK(c.modbus.rotation == labelpose::RotationConvention::kFanucWPR);
  CHECK(c.modbus.allow == std::vector<std::string>{"127.0.0.1"});
  CHECK(c.output.journal == "/tmp/j.jsonl");
}

TEST_CASE("pipeline.matching.track_corners turns tracking off, and takes only a bool", "[config]") {
  CHECK(labelpose::MatchingOptions{}.track_corners);
  const auto r = parse_config(
      std::string(kFiles) + "pipeline:\n  matching: {track_corners: false}\n", "labelposed.yaml");
  REQUIRE(r.ok());
  CHECK_FALSE(r->pipeline.matching.track_corners);
  CHECK(config_error_of(std::string(kFiles) + "pipeline:\n  matching: {track_corners: 2}\n") ==
        "labelposed.yaml:7:29: pipeline.matching.track_corners: expected true or false, got \"2\"");
}

TEST_CASE("cameras.left/right go to the aravis options with driver: aravis", "[config]") {
  const auto r = parse_config(
      "calibration: c.yaml\n"
      "cameras:\n"
      "  left: {id: \"Basler-1\", exposure_us: 5000, features: {BalanceWhiteAuto: \"Off\"}}\n"
      "  right: {id: \"Basler-2\", region: {width: 640, height: 480}}\n"
      "  driver: aravis\n"
      "  trigger: hardware\n",
      "labelposed.yaml");
  REQUIRE(r.ok());
  CHECK(r->cameras.driver == "aravis");
  CHECK(r->cameras.aravis.left.id == "Basler-1");
  CHECK(r->cameras.aravis.left.exposure_us == Approx(5000));
  CHECK(r->cameras.aravis.left.features.at("BalanceWhiteAuto") == "Off");
  CHECK(r->cameras.aravis.right.region.width == 640);
  CHECK(r->cameras.aravis.trigger == "hardware");
  // A files-driver key is unknown under the aravis driver, and the other way round.
  CHECK(config_error_of("calibration: c\ncameras:\n  driver: aravis\n  loop: true\n")
            .find("labelposed.yaml:4:3: cameras.loop: unknown key (known: driver, left, right,") ==
        0);
  CHECK(config_error_of(std::string(kFiles) + "  left: {id: x}\n")
            .find("cameras.left.id: unknown key") != std::string::npos);
}

TEST_CASE("the issue's two error examples come out as specified", "[config]") {
  CHECK(config_error_of(std::string(kFiles) + "pipeline:\n"
                                              "  matching:\n"
                                              "    max_rotation_deg: abc\n") ==
        "labelposed.yaml:8:23: pipeline.matching.max_rotation_deg: expected a number in (0, 180], "
        "got \"abc\"");
  CHECK(
      config_error_of("calibration: c\ncameras:\n  driver: files\n  lefft: {glob: x}\n")
          .find("labelposed.yaml:4:3: cameras.lefft: unknown key (known: driver, left, right, ") ==
      0);
}

TEST_CASE("cross-field rules of a module's validate() are reported", "[config]") {
  const std::string e = config_error_of(std::string(kFiles) +
                                        "pipeline:\n"
                                        "  detection: {mser_min_area: 500, mser_max_area: 400}\n");
  CHECK(e.find("labelposed.yaml:7:14: pipeline.detection.mser_max_area") == 0);
  CHECK(config_error_of("calibration: c\ncameras: {driver: files, left: {glob: a}}\n")
            .find("cameras.right.glob: missing") != std::string::npos);
  CHECK(config_error_of(std::string(kFiles) + "output: {frame: robot}\n")
            .find("output.robot_from_cam") != std::string::npos);
  CHECK(config_error_of("cameras: {driver: files, left: {glob: a}, right: {glob: b}}\n")
            .find("calibration: missing") != std::string::npos);
}

TEST_CASE("recipes overlay the top-level pipeline", "[config]") {
  const auto r =
      parse_config(std::string(kFiles) +
                       "recipes:\n"
                       "  - {number: 2, name: small, pipeline: {matching: {ratio: 0.7}}}\n"
                       "pipeline: {best_label: highest, matching: {ratio: 0.9}}\n",
                   "labelposed.yaml");
  REQUIRE(r.ok());
  REQUIRE(r->recipes.size() == 1);
  const auto* small = r->recipe_pipeline(2);
  REQUIRE(small != nullptr);
  CHECK(small->matching.ratio == Approx(0.7));
  CHECK(small->best_label == labelpose::BestLabelStrategy::highest);  // from the base
  CHECK(r->recipe_pipeline(0)->matching.ratio == Approx(0.9));
  CHECK(r->recipe_pipeline(3) == nullptr);
  CHECK(config_error_of(std::string(kFiles) + "recipes: [{number: 1}, {number: 1}]\n")
            .find("defined twice") != std::string::npos);
}

TEST_CASE("YAML syntax errors and missing files are one line with a position", "[config]") {
  CHECK(config_error_of("calibration: [unclosed\n").find("labelposed.yaml:") == 0);
  const auto r = load_config("/nonexistent/labelposed.yaml");
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().find("/nonexistent/labelposed.yaml") == 0);
}

TEST_CASE("the shipped configs load", "[config]") {
  for (const char* name : {"config/demo.yaml", "config/labelposed.example.yaml"}) {
    const std::string path = std::string(LABELPOSE_SOURCE_DIR) + "/" + name;
    INFO(path);
    const auto r = load_config(path);
    CHECK(r.ok());
    if (!r.ok()) FAIL(r.error());
  }
}
