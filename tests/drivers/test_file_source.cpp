// SPDX-License-Identifier: Apache-2.0
// FileSource: ordering, pairing, looping, bad files, recorded directories, injected loss.
#include <catch2/catch.hpp>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "drivers/file_source.hpp"
#include "drivers/source_factory.hpp"
#include "grab_ok.hpp"
#include "temp_dir.hpp"

namespace ld = labelpose::drivers;
using labelpose::test::grab_ok;
using labelpose::test::TempDir;
using namespace std::chrono_literals;

namespace {

// Each image is a flat gray value, so a grabbed pair tells which files it came from.
void write_image(const std::string& path, int value) {
  REQUIRE(cv::imwrite(path, cv::Mat(12, 16, CV_8UC1, cv::Scalar(value))));
}

int value_of(const cv::Mat& m) { return m.at<unsigned char>(0, 0); }

// Scenes written out of order (c, a, b) so that delivery order proves sorting.
ld::FileSourceOptions three_scenes(const TempDir& dir) {
  const char* names[] = {"c", "a", "b"};
  const int values[] = {30, 10, 20};
  for (int i = 0; i < 3; ++i) {
    std::filesystem::create_directories(dir.path() / names[i]);
    write_image(dir.str(std::string(names[i]) + "/left.png"), values[i]);
    write_image(dir.str(std::string(names[i]) + "/right.png"), values[i] + 100);
  }
  ld::FileSourceOptions o;
  o.left.glob = dir.str("*/left.png");
  o.right.glob = dir.str("*/right.png");
  return o;
}

}  // namespace

TEST_CASE("files: pairs are sorted by name and paired by order") {
  TempDir dir;
  ld::FileSource source(three_scenes(dir));
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  REQUIRE(source.state() == ld::SourceState::kStreaming);
  for (int k = 1; k <= 3; ++k) {
    const auto f = grab_ok(source, 100ms);
    CHECK(value_of(f.left.image) == 10 * k);
    CHECK(value_of(f.right.image) == 10 * k + 100);
    CHECK(f.sequence == static_cast<std::uint64_t>(k));
    CHECK(f.left.timestamp_ns == f.right.timestamp_ns);
    CHECK(f.left.image.type() == CV_8UC1);
  }
  CHECK(source.counters().pairs == 3);
}

TEST_CASE("files: loop true starts again and loop false ends with end_of_data") {
  TempDir dir;
  auto o = three_scenes(dir);
  SECTION("loop") {
    o.loop = true;
    ld::FileSource source(o);
    REQUIRE(source.open().empty());
    REQUIRE(source.start().empty());
    std::int64_t last_ts = 0;
    for (int k = 0; k < 7; ++k) {
      const auto f = grab_ok(source, 100ms);
      CHECK(value_of(f.left.image) == 10 * (k % 3 + 1));
      CHECK(f.left.timestamp_ns > last_ts);  // synthetic time keeps running across loops
      last_ts = f.left.timestamp_ns;
    }
  }
  SECTION("no loop") {
    o.loop = false;
    ld::FileSource source(o);
    REQUIRE(source.open().empty());
    REQUIRE(source.start().empty());
    for (int k = 0; k < 3; ++k) grab_ok(source, 100ms);
    auto r = source.grab(100ms);
    REQUIRE(std::holds_alternative<ld::GrabError>(r));
    CHECK(std::get<ld::GrabError>(r).code == ld::GrabErrorCode::kEndOfData);
  }
}

TEST_CASE("files: unequal counts and no matches are open errors") {
  TempDir dir;
  auto o = three_scenes(dir);
  std::filesystem::remove(dir.path() / "b/right.png");
  ld::FileSource source(o);
  const std::string e = source.open();
  CHECK_THAT(e, Catch::Contains("unequal") && Catch::Contains("3 left, 2 right"));
  CHECK(source.state() == ld::SourceState::kClosed);

  o.left.glob = dir.str("nothing*/left.png");
  o.right.glob = dir.str("nothing*/right.png");
  ld::FileSource none(o);
  CHECK_THAT(none.open(), Catch::Contains("no images match"));
}

TEST_CASE("files: an unreadable image fails that grab with io naming the file") {
  TempDir dir;
  auto o = three_scenes(dir);
  std::ofstream(dir.str("b/left.png")) << "this is not a png";
  ld::FileSource source(o);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  grab_ok(source, 100ms);  // a
  auto r = source.grab(100ms);
  REQUIRE(std::holds_alternative<ld::GrabError>(r));
  CHECK(std::get<ld::GrabError>(r).code == ld::GrabErrorCode::kIo);
  CHECK_THAT(std::get<ld::GrabError>(r).message, Catch::Contains("b/left.png"));
  CHECK(value_of(grab_ok(source, 100ms).left.image) == 30);  // the source goes on with c
}

TEST_CASE("files: grab before start is not_streaming and options name the bad key") {
  TempDir dir;
  ld::FileSource source(three_scenes(dir));
  auto r = source.grab(10ms);
  REQUIRE(std::holds_alternative<ld::GrabError>(r));
  CHECK(std::get<ld::GrabError>(r).code == ld::GrabErrorCode::kNotStreaming);

  ld::FileSourceOptions o;
  o.left.glob = "x";
  CHECK_THAT(o.validate(), Catch::StartsWith("cameras.right.glob"));
  o.right.glob = "y";
  o.directory = "z";
  CHECK_THAT(o.validate(), Catch::StartsWith("cameras.directory"));

  ld::SourceOptions so;
  so.driver = "firewire";
  CHECK_THAT(so.validate(), Catch::StartsWith("cameras.driver"));
  CHECK(ld::make_source(so) == nullptr);
}

TEST_CASE("files: a directory of recorded pairs (grab's output layout)") {
  TempDir dir;
  for (int k = 0; k < 4; ++k) {
    char stem[16];
    std::snprintf(stem, sizeof stem, "%04d", k);
    write_image(dir.str(std::string(stem) + "_left.png"), 40 + k);
    write_image(dir.str(std::string(stem) + "_right.png"), 140 + k);
  }
  ld::SourceOptions so;
  so.files.directory = dir.path().string();
  so.files.loop = false;
  so.files.color = true;
  REQUIRE(so.validate().empty());
  auto source = ld::make_source(so);
  REQUIRE(source != nullptr);
  REQUIRE(source->open().empty());
  REQUIRE(source->start().empty());
  for (int k = 0; k < 4; ++k) {
    const auto f = grab_ok(*source, 100ms);
    CHECK(f.left.image.type() == CV_8UC3);
    CHECK(f.left.image.at<cv::Vec3b>(0, 0)[0] == 40 + k);
    CHECK(f.right.image.at<cv::Vec3b>(0, 0)[2] == 140 + k);
  }
  std::filesystem::remove(dir.path() / "0002_right.png");
  ld::FileSource broken(so.files);
  CHECK_THAT(broken.open(), Catch::Contains("0002_left.png"));
}

TEST_CASE("files: injected loss after N pairs then reconnect") {
  TempDir dir;
  auto o = three_scenes(dir);
  o.fail_after = 2;
  o.fail_count = 2;
  ld::FileSource source(o);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  grab_ok(source, 100ms);
  grab_ok(source, 100ms);
  for (int k = 0; k < 2; ++k) {
    auto r = source.grab(10ms);
    REQUIRE(std::holds_alternative<ld::GrabError>(r));
    CHECK(std::get<ld::GrabError>(r).code == ld::GrabErrorCode::kCameraLost);
    CHECK(source.state() == ld::SourceState::kLost);
  }
  grab_ok(source, 100ms);
  CHECK(source.state() == ld::SourceState::kStreaming);
  CHECK(source.counters().reconnects == 1);
}

TEST_CASE("files: lost while the flag file exists") {
  TempDir dir;
  auto o = three_scenes(dir);
  o.lost_flag_file = dir.str("camera_lost");
  ld::FileSource source(o);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  grab_ok(source, 100ms);
  std::ofstream(o.lost_flag_file) << "";
  auto r = source.grab(10ms);
  REQUIRE(std::holds_alternative<ld::GrabError>(r));
  CHECK(std::get<ld::GrabError>(r).code == ld::GrabErrorCode::kCameraLost);
  CHECK(source.state() == ld::SourceState::kLost);
  std::filesystem::remove(o.lost_flag_file);
  grab_ok(source, 100ms);
  CHECK(source.state() == ld::SourceState::kStreaming);
  CHECK(source.counters().reconnects == 1);
}
