// SPDX-License-Identifier: Apache-2.0
// AravisStereoSource against real Aravis fake GigE Vision cameras on two loopback addresses.
#include <catch2/catch.hpp>
#include <cstring>
#include <map>
#include <optional>
#include <vector>

#include "drivers/aravis_source.hpp"
#include "fake_cameras.hpp"
#include "grab_ok.hpp"

namespace ld = labelpose::drivers;
namespace lt = labelpose::test;
using labelpose::test::grab_ok;
using namespace std::chrono_literals;

namespace {

ld::AravisStereoOptions gige_options() {
  ld::AravisStereoOptions o;
  o.left.address = lt::kLeftAddress;
  o.right.address = lt::kRightAddress;
  o.left.region = {0, 0, 320, 240};
  o.right.region = {0, 0, 320, 240};
  o.timeout_ms = 1000;
  o.reconnect_min_ms = 100;
  o.reconnect_max_ms = 800;
  return o;
}

std::uint32_t count_of(const cv::Mat& image) {
  std::uint32_t c = 0;
  std::memcpy(&c, image.data, 4);
  return c;
}

}  // namespace

TEST_CASE("aravis gige: software trigger pairs carry each camera's content by request") {
  REQUIRE(lt::enter_private_network().empty());
  lt::TaggedFakeCamera left(lt::kLeftAddress, "TL01", 60);
  lt::TaggedFakeCamera right(lt::kRightAddress, "TR01", 190);
  REQUIRE(left.running());
  REQUIRE(right.running());

  ld::AravisStereoSource source(gige_options());
  const std::string opened = source.open();
  REQUIRE(opened.empty());
  REQUIRE(source.start().empty());
  std::uint32_t last = 0;
  for (int k = 0; k < 5; ++k) {
    const auto f = grab_ok(source);
    REQUIRE(f.left.image.size() == cv::Size(320, 240));
    REQUIRE(f.right.image.size() == cv::Size(320, 240));
    CHECK(f.left.image.at<unsigned char>(100, 100) == 60);
    CHECK(f.right.image.at<unsigned char>(100, 100) == 190);
    // One trigger, one frame per camera: both counts advance together.
    CHECK(count_of(f.left.image) == count_of(f.right.image));
    CHECK(count_of(f.left.image) > last);
    last = count_of(f.left.image);
    CHECK(f.sequence == static_cast<std::uint64_t>(k + 1));
  }
  CHECK(source.counters().pairs == 5);
  CHECK_THAT(source.settings_json(), Catch::Contains("\"width\":320"));
  source.stop();
  CHECK(source.state() == ld::SourceState::kOpen);
  source.close();
  CHECK(source.state() == ld::SourceState::kClosed);
}

TEST_CASE("aravis gige: freerun pairs are matched by timestamp within the tolerance") {
  REQUIRE(lt::enter_private_network().empty());
  lt::FakeCameraProcess left(lt::kLeftAddress, "FL01");
  lt::FakeCameraProcess right(lt::kRightAddress, "FR01");
  REQUIRE(left.start().empty());
  REQUIRE(right.start().empty());
  auto o = gige_options();
  o.trigger = "freerun";
  o.sync_tolerance_ms = 5;
  // The fakes start frames on multiples of their period: at 20 and 10 Hz every right frame has
  // a left partner and every other left frame has none.
  o.left.frame_rate = 20;
  o.right.frame_rate = 10;
  ld::AravisStereoSource source(o);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  std::int64_t last = 0;
  for (int k = 0; k < 6; ++k) {
    const auto f = grab_ok(source);
    const std::int64_t dt = f.left.timestamp_ns - f.right.timestamp_ns;
    CHECK(std::abs(dt) <= 5'000'000);
    CHECK(f.left.timestamp_ns > last);
    last = f.left.timestamp_ns;
  }
  CHECK(source.counters().unpaired_frames > 0);
  source.close();
}

TEST_CASE("aravis gige: hardware trigger pairs frames by timestamp and not by order") {
  REQUIRE(lt::enter_private_network().empty());
  lt::TaggedFakeCamera left(lt::kLeftAddress, "HL01", 70);
  lt::TaggedFakeCamera right(lt::kRightAddress, "HR01", 170);
  REQUIRE(left.running());
  REQUIRE(right.running());
  auto o = gige_options();
  o.trigger = "hardware";
  // The fakes have no input line; the test fires their trigger itself (see pulse()).
  o.trigger_source = "Software";
  o.sync_tolerance_ms = 10;
  ld::AravisStereoSource source(o);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  // Without pulses there is nothing to pair: a clear timeout, the cameras stay fine.
  auto r = source.grab(300ms);
  REQUIRE(std::holds_alternative<ld::GrabError>(r));
  CHECK(std::get<ld::GrabError>(r).code == ld::GrabErrorCode::kTimeout);

  // The fake takes a pending trigger at its next frame slot: it reads the register, clears it and
  // fills the frame. So each camera gets exactly one pulse per frame and the test waits (bounded)
  // for that frame; pulsing again while a slow fake is between clearing and filling would queue a
  // second frame (a loaded TSan run did that). Returns the frame count each camera stamped.
  const auto fire = [](std::initializer_list<lt::TaggedFakeCamera*> cams) {
    std::vector<std::uint32_t> before;
    for (auto* c : cams) before.push_back(c->filled());
    // A real line reaches both cameras at once; two register writes are only "at once" if no
    // frame slot of the fakes' shared time grid falls between them.
    if (const auto us = (*cams.begin())->us_to_next_slot(); us < 15000) {
      std::this_thread::sleep_for(std::chrono::microseconds(us + 3000));
    }
    for (auto* c : cams) c->pulse();
    std::vector<std::uint32_t> after;
    for (int wait = 0; wait < 1000 && after.empty(); ++wait) {
      std::this_thread::sleep_for(5ms);
      std::size_t i = 0;
      bool all = true;
      for (auto* c : cams) all = all && c->filled() > before[i++];
      if (all) {
        for (auto* c : cams) after.push_back(c->filled());
      }
    }
    return after;
  };
  // Each pulse of both cameras is one event: the pair it yields must be those two frames. Pairs
  // come oldest first, so a pair whose grab timed out on a loaded machine may arrive with a later
  // grab; should the two writes land in different frame slots, their frames are too far apart to
  // pair at all. Either way the test pulses again (bounded) and only asks that every pair is one
  // pulse's two frames, and that the pair it waits for is one of a pulse from `first_left` on.
  std::map<std::uint32_t, std::uint32_t> pulsed;  // left frame count -> right frame count
  const auto pulse_and_grab = [&](std::uint32_t first_left) {
    for (int attempt = 0; attempt < 10; ++attempt) {
      const auto counts = fire({&left, &right});
      REQUIRE(counts.size() == 2);
      pulsed[counts[0]] = counts[1];
      auto g = source.grab(3000ms);
      auto* p = std::get_if<ld::StereoFrame>(&g);
      if (p == nullptr) continue;
      const std::uint32_t lc = count_of(p->left.image);
      const std::uint32_t rc = count_of(p->right.image);
      INFO("pair of left frame " << lc << " and right frame " << rc);
      REQUIRE(pulsed.count(lc) == 1);
      CHECK(pulsed[lc] == rc);
      CHECK(std::abs(p->left.timestamp_ns - p->right.timestamp_ns) <= 10'000'000);
      if (lc >= first_left) return std::move(*p);
    }
    FAIL("no pair from 10 pulses");
    return ld::StereoFrame{};
  };
  auto f = pulse_and_grab(0);
  CHECK(f.left.image.at<unsigned char>(9, 9) == 70);
  CHECK(f.right.image.at<unsigned char>(9, 9) == 170);

  // The right camera misses a pulse: its partner-less left frame must be dropped, and from now on
  // each pair has a left count one pulse further on than the right one.
  const auto unpaired_before = source.counters().unpaired_frames;
  const auto lone = fire({&left});
  REQUIRE(lone.size() == 1);
  std::this_thread::sleep_for(100ms);
  for (int k = 0; k < 2; ++k) {
    f = pulse_and_grab(lone[0] + 1);
    CHECK(count_of(f.left.image) > count_of(f.right.image));
  }
  CHECK(source.counters().unpaired_frames > unpaired_before);
  source.close();
}

TEST_CASE("aravis gige: a killed camera is reported lost and reconnected with its settings") {
  REQUIRE(lt::enter_private_network().empty());
  lt::FakeCameraProcess left(lt::kLeftAddress, "LL01");
  lt::FakeCameraProcess right(lt::kRightAddress, "LR01");
  REQUIRE(left.start().empty());
  REQUIRE(right.start().empty());
  auto o = gige_options();
  o.left.exposure_us = 4321;
  o.right.exposure_us = 4321;
  ld::AravisStereoSource source(o);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  grab_ok(source);
  CHECK(source.last_loss().empty());

  left.kill();
  // The next grabs fail with camera_lost (trigger or heartbeat failure), never hang.
  bool lost = false;
  for (int k = 0; k < 10 && !lost; ++k) {
    auto r = source.grab(1000ms);
    if (auto* e = std::get_if<ld::GrabError>(&r)) lost = e->code == ld::GrabErrorCode::kCameraLost;
  }
  REQUIRE(lost);
  CHECK(source.state() == ld::SourceState::kLost);
  auto r = source.grab(1000ms);
  REQUIRE(std::holds_alternative<ld::GrabError>(r));
  CHECK(std::get<ld::GrabError>(r).code == ld::GrabErrorCode::kCameraLost);
  CHECK_THAT(std::get<ld::GrabError>(r).message, Catch::Contains("lost"));
  CHECK_THAT(source.last_loss(), Catch::Contains("LL01"));

  // Back after a restart, which resets the fake's registers to its defaults.
  REQUIRE(left.start().empty());
  for (int k = 0; k < 150 && source.state() != ld::SourceState::kStreaming; ++k) {
    std::this_thread::sleep_for(100ms);
  }
  REQUIRE(source.state() == ld::SourceState::kStreaming);
  CHECK(source.counters().reconnects >= 1);
  // Why it was lost is kept once it is back: an owner that looks only now still learns it.
  CHECK_THAT(source.last_loss(), Catch::Contains("LL01"));
  std::string exposure;
  REQUIRE(source.read_feature(false, "ExposureTimeAbs", exposure).empty());
  CHECK(std::stod(exposure) == Approx(4321).margin(1));
  const auto f = grab_ok(source);
  CHECK(f.left.image.size() == cv::Size(320, 240));
  source.close();
}

TEST_CASE("aravis gige: unknown camera or feature and a timeout are clear errors") {
  REQUIRE(lt::enter_private_network().empty());
  lt::FakeCameraProcess left(lt::kLeftAddress, "EL01");
  lt::FakeCameraProcess right(lt::kRightAddress, "ER01");
  REQUIRE(left.start().empty());
  REQUIRE(right.start().empty());
  SECTION("unknown id") {
    auto o = gige_options();
    o.left.address.clear();
    o.left.id = "NoSuchVendor-0000";
    ld::AravisStereoSource source(o);
    CHECK_THAT(source.open(), Catch::StartsWith("cameras.left.id: no camera with id"));
    CHECK(source.state() == ld::SourceState::kClosed);
  }
  SECTION("unknown serial") {
    auto o = gige_options();
    o.right.address.clear();
    o.right.serial = "XX99";
    ld::AravisStereoSource source(o);
    CHECK_THAT(source.open(), Catch::StartsWith("cameras.right.serial: no camera with serial"));
  }
  SECTION("no camera at the address") {
    auto o = gige_options();
    o.right.address = "127.0.0.9";
    ld::AravisStereoSource source(o);
    CHECK_THAT(source.open(), Catch::StartsWith("cameras.right: cannot open camera '127.0.0.9'"));
  }
  SECTION("unknown and read-only features") {
    auto o = gige_options();
    o.left.features["NoSuchFeature"] = "1";
    ld::AravisStereoSource source(o);
    CHECK_THAT(source.open(),
               Catch::StartsWith("cameras.left.features.NoSuchFeature: unknown feature"));
    o.left.features.clear();
    o.right.features["SensorWidth"] = "100";
    ld::AravisStereoSource ro(o);
    CHECK_THAT(ro.open(), Catch::StartsWith("cameras.right.features.SensorWidth: read-only"));
  }
  SECTION("a known feature is set and read back") {
    auto o = gige_options();
    o.left.features["GainRaw"] = "3";
    ld::AravisStereoSource source(o);
    REQUIRE(source.open().empty());
    std::string v;
    REQUIRE(source.read_feature(false, "GainRaw", v).empty());
    CHECK(v == "3");
    CHECK_THAT(source.settings_json(), Catch::Contains("\"GainRaw\":\"3\""));
  }
  SECTION("timeout") {
    // A software-triggered frame takes tens of ms: a 1 ms grab times out, the cameras are fine.
    ld::AravisStereoSource source(gige_options());
    REQUIRE(source.open().empty());
    REQUIRE(source.start().empty());
    auto r = source.grab(1ms);
    REQUIRE(std::holds_alternative<ld::GrabError>(r));
    CHECK(std::get<ld::GrabError>(r).code == ld::GrabErrorCode::kTimeout);
    CHECK_THAT(std::get<ld::GrabError>(r).message, Catch::Contains("timeout"));
    CHECK(source.state() == ld::SourceState::kStreaming);
    CHECK(source.counters().timeouts == 1);
    grab_ok(source);
  }
}

TEST_CASE("aravis gige: pixel format and region and binning are applied and read back") {
  REQUIRE(lt::enter_private_network().empty());
  lt::FakeCameraProcess left(lt::kLeftAddress, "PL01");
  lt::FakeCameraProcess right(lt::kRightAddress, "PR01");
  REQUIRE(left.start().empty());
  REQUIRE(right.start().empty());
  auto o = gige_options();
  o.left.pixel_format = "BayerRG8";
  o.left.output = "bgr";
  o.left.region = {16, 8, 200, 100};
  o.right.binning = 2;
  o.right.region = {0, 0, 120, 90};
  o.right.gain_db = 2;
  ld::AravisStereoSource source(o);
  REQUIRE(source.open().empty());
  const std::string settings = source.settings_json();
  CHECK_THAT(settings, Catch::Contains("\"pixel_format\":\"BayerRG8\""));
  CHECK_THAT(settings,
             Catch::Contains("\"region\":{\"x\":16,\"y\":8,\"width\":200,\"height\":100}"));
  CHECK_THAT(settings, Catch::Contains("\"binning\":2"));
  std::string gain;
  REQUIRE(source.read_feature(true, "GainRaw", gain).empty());
  CHECK(gain == "2");
  REQUIRE(source.start().empty());
  const auto f = grab_ok(source);
  CHECK(f.left.image.type() == CV_8UC3);
  CHECK(f.left.image.size() == cv::Size(200, 100));
  CHECK(f.right.image.type() == CV_8UC1);
  CHECK(f.right.image.size() == cv::Size(120, 90));
  source.close();

  o.left.pixel_format = "Mono8";
  o.left.region = {0, 0, 100000, 100};
  ld::AravisStereoSource too_wide(o);
  CHECK_THAT(too_wide.open(), Catch::StartsWith("cameras.left.region"));
}

TEST_CASE("aravis gige: incomplete frames are dropped and counted and never paired") {
  REQUIRE(lt::enter_private_network().empty());
  // The fakes drop 1 % of their stream packets (a frame here is ~55 packets); resends recover
  // some frames, the rest arrive incomplete.
  lt::FakeCameraProcess left(lt::kLeftAddress, "DL01", 10);
  lt::FakeCameraProcess right(lt::kRightAddress, "DR01", 10);
  REQUIRE(left.start().empty());
  REQUIRE(right.start().empty());
  auto o = gige_options();
  o.trigger = "freerun";
  o.left.frame_rate = 20;
  o.right.frame_rate = 20;
  o.sync_tolerance_ms = 5;
  ld::AravisStereoSource source(o);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  int pairs = 0;
  for (int k = 0; k < 40 && (pairs < 3 || source.counters().incomplete_frames == 0); ++k) {
    auto r = source.grab(1000ms);
    if (auto* f = std::get_if<ld::StereoFrame>(&r)) {
      ++pairs;
      CHECK(f->left.image.size() == cv::Size(320, 240));
      CHECK(f->right.image.size() == cv::Size(320, 240));
    } else {
      CHECK(std::get<ld::GrabError>(r).code == ld::GrabErrorCode::kTimeout);
    }
  }
  CHECK(pairs >= 3);
  CHECK(source.counters().incomplete_frames > 0);
  source.close();
}
