// SPDX-License-Identifier: Apache-2.0
// Calibration and robot_from_cam files that once crashed or exhausted memory (tests/fuzz finds).
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "pipeline/rigid_transform.hpp"
#include "pipeline/stereo_calibration.hpp"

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
  CHECK(huge.error() == "c.yaml:8: D1: rows must be an integer 1..16");
  const auto negative =
      labelpose::parse_stereo_calibration(calibration_with("M2", "3", "-3"), "c.yaml");
  REQUIRE_FALSE(negative.ok());
  CHECK(negative.error() == "c.yaml:13: M2: cols must be an integer 1..16");
  const auto text_rows =
      labelpose::parse_stereo_calibration(calibration_with("T", "three", "1"), "c.yaml");
  REQUIRE_FALSE(text_rows.ok());
  CHECK(text_rows.error() == "c.yaml:28: T: rows must be an integer 1..16");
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
  CHECK(huge.error() == "r.yaml:2: robot_from_cam: rows must be an integer 1..4");
  const auto scalar = labelpose::parse_robot_from_cam("%YAML:1.0\nrobot_from_cam: 5\n", "r.yaml");
  REQUIRE_FALSE(scalar.ok());
  CHECK(scalar.error() == "r.yaml:2: robot_from_cam: not an opencv-matrix");
  CHECK_FALSE(labelpose::parse_robot_from_cam("", "r.yaml").ok());
}

TEST_CASE("XML, gzip and NUL bytes are refused with a message saying so", "[pipeline]") {
  // fuzz_calibration's find: OpenCV 4.6's XML parser dereferences a null pointer when an
  // attribute's '=' ends the text (a file cut short) or is followed by a NUL byte. We read
  // YAML and JSON only (pipeline/storage_file.hpp).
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
  const auto gz =
      labelpose::parse_stereo_calibration(std::string("\x1f\x8b\x08\0\0", 5), "c.yaml.gz");
  REQUIRE_FALSE(gz.ok());
  CHECK_THAT(gz.error(), Catch::StartsWith("c.yaml.gz: gzip-compressed"));
}

TEST_CASE("text OpenCV's YAML reader looped on is refused with its line", "[pipeline]") {
  // fuzz_calibration's finds, reduced: Debian's OpenCV 4.6 FileStorage never returns from any of
  // these. yaml-cpp reads them (pipeline/storage_file.hpp); each is an error naming the line.
  const std::pair<const char*, const char*> cases[] = {
      {"%YAML:1.0\n----x\nr---\nr", "c.yaml:2: expected 'key: value' lines at the top level"},
      {"%YAML:1.0\nt: d\n.---\n ", "c.yaml: missing key 'M1'"},
      {"%YAML:1.0\n a: d\n- x\n- y\n", "c.yaml:3: a second YAML document; the file must hold one"},
      {"%YAML:1.0\n a: }\n- x\n- y\n", "c.yaml:2:5: illegal flow end"},
      {"%YAML:1.0#YAML:1.0x\n# = roata: [m: Sols: 4\n   dt: d\n  -\t###ldHandEye "
       "AML:1.0SHA@\"\n\n-, -%",
       "c.yaml:4: a second YAML document; the file must hold one"},
  };
  // And one yaml-cpp's LoadAll looped on (fuzz_calibration, reduced from 37 bytes): a lone ','.
  const auto comma = labelpose::parse_stereo_calibration("%YAML:1.0\n,\n", "c.yaml");
  REQUIRE_FALSE(comma.ok());
  CHECK(comma.error() == "c.yaml:2: a second YAML document; the file must hold one");
  for (const auto& [text, expected] : cases) {
    INFO(text);
    const auto r = labelpose::parse_stereo_calibration(text, "c.yaml");
    REQUIRE_FALSE(r.ok());
    CHECK_THAT(r.error(), Catch::StartsWith(expected));
  }
}

TEST_CASE("calibration files as OpenCV writes them are read; a key given twice is not",
          "[pipeline]") {
  // YAML with a document marker, a comment, and matrices over several lines.
  const std::string yaml = calibration_with("", "", "");
  REQUIRE(labelpose::parse_stereo_calibration(yaml, "c.yaml").ok());
  // The same in OpenCV's JSON form ("type_id" instead of the !!opencv-matrix tag).
  const std::string json =
      R"({ "M1": { "type_id": "opencv-matrix", "rows": 3, "cols": 3, "dt": "d",)"
      R"( "data": [ 1000, 0, 640, 0, 1000, 480, 0, 0, 1 ] },)"
      R"( "D1": { "type_id": "opencv-matrix", "rows": 1, "cols": 5, "dt": "d", "data": [0,0,0,0,0] },)"
      R"( "M2": { "type_id": "opencv-matrix", "rows": 3, "cols": 3, "dt": "d",)"
      R"( "data": [ 1000, 0, 640, 0, 1000, 480, 0, 0, 1 ] },)"
      R"( "D2": { "type_id": "opencv-matrix", "rows": 1, "cols": 5, "dt": "d", "data": [0,0,0,0,0] },)"
      R"( "R": { "type_id": "opencv-matrix", "rows": 3, "cols": 3, "dt": "d",)"
      R"( "data": [ 1, 0, 0, 0, 1, 0, 0, 0, 1 ] },)"
      R"( "T": { "type_id": "opencv-matrix", "rows": 3, "cols": 1, "dt": "d", "data": [-100, 0, 0] },)"
      R"( "image_width": 1280, "image_height": 960 })";
  const auto from_json = labelpose::parse_stereo_calibration(json, "c.json");
  REQUIRE(from_json.ok());
  CHECK(from_json->image_width == 1280);
  CHECK(from_json->T[0] == -100);
  CHECK(from_json->M1(0, 2) == 640);

  const auto twice = labelpose::parse_stereo_calibration(yaml + "T: 3\n", "c.yaml");
  REQUIRE_FALSE(twice.ok());
  CHECK(twice.error() == "c.yaml:33: T: given twice (first at line 28)");
  const auto rows_twice = labelpose::parse_stereo_calibration(
      "%YAML:1.0\nM1: !!opencv-matrix\n  rows: 3\n  rows: 3\n  cols: 3\n  dt: d\n"
      "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n",
      "c.yaml");
  REQUIRE_FALSE(rows_twice.ok());
  CHECK(rows_twice.error() == "c.yaml:2: M1: rows given twice");
  const auto short_data = labelpose::parse_stereo_calibration(
      "%YAML:1.0\nM1: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [1, 2]\n", "c.yaml");
  REQUIRE_FALSE(short_data.ok());
  CHECK(short_data.error() == "c.yaml:2: M1: data holds 2 values, rows x cols 3x3 needs 9");
  // D1 (line 8) with one value changed.
  const auto with_d1 = [&](const std::string& dt, const std::string& data) {
    std::string t = yaml;
    const std::string d1 = "   dt: d\n   data: [0, 0, 0, 0, 0]";
    t.replace(t.find(d1), d1.size(), "   dt: " + dt + "\n   data: [" + data + "]");
    return labelpose::parse_stereo_calibration(t, "c.yaml");
  };
  REQUIRE(with_d1("u", "0, 1, 0, 255, 0").ok());
  const struct {
    const char *dt, *data, *expected;
  } refused[] = {
      {"d", "0, x, 0, 0, 0", "c.yaml:8: D1: data[1] is not a number"},
      {"u", "0, 0, 0, 300, 0", "c.yaml:8: D1: data[3] = 300 does not fit dt 'u'"},
      {"i", "0, 0, 0.5, 0, 0", "c.yaml:8: D1: data[2] = 0.5 does not fit dt 'i'"},
      {"3d", "0, 0, 0, 0, 0",
       "c.yaml:8: D1: dt must be one element type of u, c, w, s, i, f, d, h"},
  };
  for (const auto& c : refused) {
    INFO("dt " << c.dt << ", data " << c.data);
    const auto r = with_d1(c.dt, c.data);
    REQUIRE_FALSE(r.ok());
    CHECK(r.error() == c.expected);
  }
  const auto width = labelpose::parse_stereo_calibration(yaml + "image_width: wide\n", "c.yaml");
  REQUIRE_FALSE(width.ok());
  CHECK(width.error() == "c.yaml:33: image_width: expected an integer");
}

TEST_CASE("every calibration input that once crashed the loaders is refused cleanly",
          "[pipeline]") {
  // The fuzz corpus keeps them; each must come back as an error, never as an exception.
  for (const char* name :
       {"regression-oversized-matrix", "regression-xml-attribute-at-end", "regression-length-error",
        "regression-nested-brackets-hang", "regression-xml-control-bytes",
        "regression-dash-line-hang", "regression-dot-dash-hang", "regression-dedent-item-hang",
        "regression-unbalanced-brace-hang", "regression-flow-in-comment-hang",
        "regression-comma-loadall-hang"}) {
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

TEST_CASE("a calibration file is read whole up to 1 MiB, and refused beyond it", "[pipeline]") {
  const auto path = std::filesystem::temp_directory_path() / "labelpose_long_calib.yaml";
  // A technician's notes above the matrices: more than one read's worth of text before them.
  const std::string note = "# mounted on cell 4, re-checked after the bracket was replaced\n";
  std::string notes;
  while (notes.size() < 200 * 1024) notes += note;
  const std::string calibration = calibration_with("", "", "");
  const std::string body = calibration.substr(calibration.find("---\n") + 4);
  std::ofstream(path) << "%YAML:1.0\n---\n" << notes << body;
  const auto long_file = labelpose::load_stereo_calibration(path.string());
  REQUIRE(long_file.ok());
  CHECK(long_file->T[0] == -100.0);

  while (notes.size() <= 1024 * 1024) notes += note;
  std::ofstream(path) << "%YAML:1.0\n---\n" << notes << body;
  const auto too_long = labelpose::load_stereo_calibration(path.string());
  REQUIRE_FALSE(too_long.ok());
  CHECK(too_long.error() == path.string() + ": larger than 1 MiB; not a calibration file");
  std::filesystem::remove(path);
}
