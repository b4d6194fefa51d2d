// SPDX-License-Identifier: Apache-2.0
// The hand-eye robot pose file (config/robot_poses): the documented example and its errors.
#include <catch2/catch.hpp>
#include <string>

#include "config/robot_poses.hpp"

using labelpose::config::parse_robot_poses;

TEST_CASE("robot poses: the documented example reads three poses", "[config]") {
  const std::string text =
      "convention: kuka_abc\n"
      "units: mm\n"
      "poses:\n"
      "  - {x: 612.4, y: -35.0, z: 402.8, a: 12.5, b: -3.0, c: 178.2}\n"
      "  - {x: 640.0, y: 10.2, z: 380.0, a: -20.0, b: 15.0, c: 170.0}\n"
      "  - matrix: [1, 0, 0, 600,  0, -1, 0, 0,  0, 0, -1, 400,  0, 0, 0, 1]\n";
  const auto poses = parse_robot_poses(text, "poses.yaml");
  REQUIRE(poses.ok());
  REQUIRE(poses->size() == 3);
  CHECK((*poses)[0].t_mm[0] == Approx(612.4));
  CHECK((*poses)[2].t_mm[2] == Approx(400));
  CHECK((*poses)[2].R(1, 1) == Approx(-1));
}

TEST_CASE("robot poses: errors are one line with file, line and key", "[config]") {
  auto error_of = [](const std::string& text) {
    const auto r = parse_robot_poses(text, "poses.yaml");
    REQUIRE_FALSE(r.ok());
    return r.error();
  };
  CHECK(error_of("convention: kuka_abc\nposes:\n  - {x: 1, y: 2, z: 3, a: 0, b: 0}\n") ==
        "poses.yaml:3: pose lacks key 'c'");
  // Not a word where a word is expected (yaml-cpp would throw a bare conversion error).
  CHECK(error_of("convention: [kuka_abc]\nposes: [{matrix: []}]\n") ==
        "poses.yaml:1: convention: expected a word");
  CHECK(error_of("convention: matrix\nunits: {mm: 1}\nposes: []\n") ==
        "poses.yaml:2: units: expected a word");
  CHECK(error_of("convention: matrix\nunits: m\nposes: []\n") ==
        "poses.yaml:2: units: only mm is supported");
  CHECK(error_of("") == "poses.yaml: expected a map with convention and poses");
  CHECK(error_of("convention: matrix\nposes: [{x: 1}]\n") ==
        "poses.yaml:2: pose lacks key 'matrix'");
  CHECK(error_of("convention: matrix\nposes: [{matrix: [1, 2]}]\n") ==
        "poses.yaml:2: matrix: expected 16 numbers (row-major 4x4)");
  CHECK(error_of("poses: [\n").rfind("poses.yaml:", 0) == 0);
  // fuzz_robot_poses' find: .nan and .inf are numbers to YAML and were accepted as positions.
  CHECK(error_of(
            "convention: fanuc_wpr\nposes:\n  - {x: 500, y: 0, z: .NAN, w: 180, p: 0, r: 97}\n") ==
        "poses.yaml:3: z: expected a finite number, not .NAN");
  CHECK(error_of("convention: kuka_abc\nposes:\n  - {x: 1, y: 2, z: 3, a: -.inf, b: 0, c: 0}\n") ==
        "poses.yaml:3: a: expected a finite number, not -.inf");
}
