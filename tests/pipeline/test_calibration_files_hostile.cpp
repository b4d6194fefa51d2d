// SPDX-License-Identifier: Apache-2.0
// Calibration and robot_from_cam files that once crashed or exhausted memory (tests/fuzz finds).
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "pipeline/rigid_transform.hpp"
#include "pipeline/stereo_calibration.hpp"
#include "pipeline/storage_text_check.hpp"

namespace {

/// A valid sample calibration whose key `key` claims rows x cols elements.
std::string calibration_with(const std::string& key, const std::string& rows,
                             const std::string& cols) {
  auto matrix = [&](const std::string& k, const char* r, const char* c, const char* data) {
    const bool hit = k == key;
    return k + ": !!opencv-matrix\n   rows: " + (hit ? rows : r) +
           "\n   cols: " + (hit ? cols : c) + "\n   dt: d\n   data: [" + data + "]\n";
  };
  return "%YAML:1.0\n---\n" + matrix("M1", "3", "3", "1000, 0, 640, 0, 1000, 480, 0, 0, 1") +
         matrix("D1", "1", "5", "0, 0, 0, 0, 0") +
         matrix("M2", "3", "3", "1000, 0, 640, 0, 1000, 480, 0, 0, 1") +
         matrix("D2", "1", "5", "0, 0, 0, 0, 0") +
         matrix("R", "3", "3", "1, 0, 0, 0, 1, 0, 0, 0, 1") + matrix("T", "3", "1", "-100, 0, 0");
}

}  // namespace

TEST_CASE("a calibration matrix claiming a huge size is refused before OpenCV allocates it",
          "[pipeline]") {
  REQUIRE(labelpose::parse_stereo_calibration(calibration_with("", "", ""), "c.yaml").ok());
  // fuzz_calibration's find: D1 with 100000 x 100000 doubles made OpenCV ask for 80 GB, and the
  // std::bad_alloc escaped the loader (the daemon would have died on a SIGHUP).
  const auto huge =
      labelpose::parse_stereo_calibration(calibration_with("D1", "100000", "100000"), "c.yaml");
  REQUIRE_FALSE(huge.ok());
  CHECK(huge.error() == "c.yaml: D1: rows must be an integer 1..16");
  const auto negative =
      labelpose::parse_stereo_calibration(calibration_with("M2", "3", "-3"), "c.yaml");
  REQUIRE_FALSE(negative.ok());
  CHECK(negative.error() == "c.yaml: M2: cols must be an integer 1..16");
  const auto text_rows =
      labelpose::parse_stereo_calibration(calibration_with("T", "three", "1"), "c.yaml");
  REQUIRE_FALSE(text_rows.ok());
  CHECK(text_rows.error() == "c.yaml: T: rows must be an integer 1..16");
}

TEST_CASE("robot_from_cam must be a small opencv-matrix", "[pipeline]") {
  const std::string ok =
      "%YAML:1.0\nrobot_from_cam: !!opencv-matrix\n  rows: 4\n  cols: 4\n  dt: d\n"
      "  data: [1, 0, 0, 1, 0, 1, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1]\n";
  REQUIRE(labelpose::parse_robot_from_cam(ok, "r.yaml").ok());
  const auto huge = labelpose::parse_robot_from_cam(
      "%YAML:1.0\nrobot_from_cam: !!opencv-matrix\n  rows: 65536\n  cols: 65536\n  dt: d\n"
      "  data: [1]\n",
      "r.yaml");
  REQUIRE_FALSE(huge.ok());
  CHECK(huge.error() == "r.yaml: robot_from_cam: rows must be an integer 1..4");
  const auto scalar = labelpose::parse_robot_from_cam("%YAML:1.0\nrobot_from_cam: 5\n", "r.yaml");
  REQUIRE_FALSE(scalar.ok());
  CHECK(scalar.error() == "r.yaml: robot_from_cam: not an opencv-matrix");
  CHECK_FALSE(labelpose::parse_robot_from_cam("", "r.yaml").ok());
}

TEST_CASE("XML and NUL bytes are refused before OpenCV's parser sees them", "[pipeline]") {
  // fuzz_calibration's find: OpenCV 4.6's XML parser dereferences a null pointer when an
  // attribute's '=' ends the text (a file cut short) or is followed by a NUL byte.
  const auto cut = labelpose::parse_stereo_calibration("<?xml version=", "c.xml");
  REQUIRE_FALSE(cut.ok());
  CHECK_THAT(cut.error(), Catch::StartsWith("c.xml: XML is not accepted"));
  const auto nul =
      labelpose::parse_robot_from_cam(std::string("<?xml version=\"1.0\"?><a b=\0>", 28), "r.xml");
  REQUIRE_FALSE(nul.ok());
  CHECK(nul.error() == "r.xml: contains a NUL byte at offset 26 (not a text file)");

  const auto path = std::filesystem::temp_directory_path() / "labelpose_truncated_calib.xml";
  std::ofstream(path) << "<?xml version=\"1.0\"?>\n<opencv_storage>\n<M1 type_id=";
  const auto from_file = labelpose::load_stereo_calibration(path.string());
  REQUIRE_FALSE(from_file.ok());
  CHECK_THAT(from_file.error(), Catch::StartsWith(path.string() + ": XML is not accepted"));
  std::filesystem::remove(path);
}

TEST_CASE("a line OpenCV's YAML reader would loop on is refused with its number", "[pipeline]") {
  // fuzz_calibration's find, reduced: OpenCV 4.6 never returns from this (21 bytes).
  const auto r = labelpose::parse_stereo_calibration("%YAML:1.0\n----x\nr---\nr", "c.yaml");
  REQUIRE_FALSE(r.ok());
  CHECK_THAT(r.error(), Catch::StartsWith("c.yaml: line 2: expected"));
  // A second one (20 bytes): "---" inside a line after a key line.
  const auto r2 = labelpose::parse_stereo_calibration("%YAML:1.0\nt: d\n.---\n ", "c.yaml");
  REQUIRE_FALSE(r2.ok());
  CHECK_THAT(r2.error(), Catch::StartsWith("c.yaml: line 3: expected"));
  // A third (30 bytes): items indented less than the first key.
  const auto r3 = labelpose::parse_stereo_calibration("%YAML:1.0\n a: d\n- x\n- y\n", "c.yaml");
  REQUIRE_FALSE(r3.ok());
  CHECK(r3.error() == "c.yaml: line 3: indented less than line 2, the first key");
  // A fourth (CI's 20 s run): an unmatched '}' hid the lines after it from the checks.
  const auto r4 = labelpose::parse_stereo_calibration("%YAML:1.0\n a: }\n- x\n- y\n", "c.yaml");
  REQUIRE_FALSE(r4.ok());
  CHECK(r4.error() == "c.yaml: line 2: '}' closes no bracket");
  // Indentation as OpenCV writes it (top-level keys at the left, items under a key) passes.
  CHECK(labelpose::check_storage_text("%YAML:1.0\n---\nposes:\n   -\n      R: 1\n   - 2\nn: 3\n")
            .ok());
  // What OpenCV writes (document marker, matrices over several lines, comments) still passes.
  CHECK(
      labelpose::check_storage_text("%YAML:1.0\n---\n# rig 1\nM1: !!opencv-matrix\n   rows: 3\n"
                                    "   cols: 3\n   dt: d\n   data: [ 1., 0., 0.,\n       0., 1., "
                                    "0., 0., 0., 1. ]\nimage_width: 1280\n")
          .ok());
}

TEST_CASE("every calibration input that once crashed the loaders is refused cleanly",
          "[pipeline]") {
  // The fuzz corpus keeps them; each must come back as an error, never as an exception.
  for (const char* name :
       {"regression-oversized-matrix", "regression-xml-attribute-at-end", "regression-length-error",
        "regression-nested-brackets-hang", "regression-xml-control-bytes",
        "regression-dash-line-hang", "regression-dot-dash-hang", "regression-dedent-item-hang",
        "regression-unbalanced-brace-hang"}) {
    const auto path = std::string(LABELPOSE_SOURCE_DIR) + "/tests/fuzz/corpus/calibration/" + name;
    std::ifstream in(path, std::ios::binary);
    REQUIRE(in);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    INFO(name);
    CHECK_FALSE(labelpose::parse_stereo_calibration(text, name).ok());
    CHECK_FALSE(labelpose::parse_robot_from_cam(text, name).ok());
    CHECK_FALSE(labelpose::load_stereo_calibration(path).ok());
    CHECK_FALSE(labelpose::load_robot_from_cam(path).ok());
  }
}
