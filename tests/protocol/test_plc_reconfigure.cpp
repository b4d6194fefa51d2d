// SPDX-License-Identifier: Apache-2.0
// PlcServer: every request the server answers itself is reported once; a running server takes new
// options (address, allowlist, word order, rotation) without losing its register image.
#include <catch2/catch.hpp>
#include <map>
#include <mutex>
#include <vector>

#include "fake_daemon.hpp"

using namespace labelpose;
using namespace labelpose::protocol;
using test::Client;
using test::FakeDaemon;

namespace {

/// FakeDaemon that also keeps what on_answered reported.
class RecordingDaemon : public FakeDaemon {
 public:
  void on_answered(const AnsweredRequest& a) override {
    std::lock_guard lock(mutex_);
    answered_.push_back(a);
  }
  std::vector<AnsweredRequest> answered() {
    std::lock_guard lock(mutex_);
    return answered_;
  }

 private:
  std::mutex mutex_;
  std::vector<AnsweredRequest> answered_;
};

constexpr std::uint16_t kLocate = 1, kSelect = 2, kReset = 3, kRecipe = 4;

double f32(const std::vector<std::uint16_t>& block100, std::uint16_t address, WordOrder order) {
  return decode_f32(&block100[address - 100], order);
}

}  // namespace

TEST_CASE("server: every request answered by the server is reported once, an accepted LOCATE not",
          "[protocol]") {
  RecordingDaemon daemon;
  daemon.add_recipe(3);
  PlcServer server(protocol::test::loopback_options(), daemon);
  REQUIRE(server.start());
  daemon.run_auto(server, 2);
  Client plc(server.bound_port());
  REQUIRE(plc.connected());
  REQUIRE(!plc.run(kLocate, 0, 1).empty());
  REQUIRE(!plc.run(kSelect, 1, 2).empty());
  REQUIRE(!plc.run(kSelect, 7, 3).empty());
  REQUIRE(!plc.run(9, 5, 4).empty());
  REQUIRE(!plc.run(kRecipe, 3, 5).empty());
  REQUIRE(!plc.run(kReset, 0, 6).empty());
  REQUIRE(plc.write(0, {kReset, 0, 6}) == 0);  // the same id again: nothing runs
  daemon.stop_auto();
  server.stop();

  const auto answered = daemon.answered();
  std::map<int, AnsweredRequest> by_id;
  for (const auto& a : answered) CHECK(by_id.emplace(a.request_id, a).second);  // once each
  REQUIRE(by_id.size() == 5);
  CHECK(by_id.count(1) == 0);  // the daemon reports its own LOCATEs
  CHECK(by_id[2].command == kSelect);
  CHECK(by_id[2].status == PlcStatus::kOk);
  CHECK(by_id[2].result_index == 1);
  CHECK(by_id[2].label_count == 2);
  CHECK(by_id[2].frame_seq == 1001);
  REQUIRE(by_id[2].label);
  CHECK(by_id[2].label->centroid_mm == test::make_label(1).centroid_mm);
  CHECK(by_id[3].status == PlcStatus::kBadIndex);
  CHECK(by_id[3].argument == 7);
  CHECK(!by_id[3].label);
  CHECK(by_id[4].status == PlcStatus::kBadCommand);
  CHECK(by_id[4].command == 9);
  CHECK(by_id[5].status == PlcStatus::kOk);
  CHECK(by_id[5].command == kRecipe);
  CHECK(by_id[6].command == kReset);
}

TEST_CASE("server: BUSY and the sticky CAMERA_ERROR are reported as answered by the server",
          "[protocol]") {
  RecordingDaemon daemon;
  PlcServer server(protocol::test::loopback_options(), daemon);
  REQUIRE(server.start());
  Client plc(server.bound_port());
  REQUIRE(plc.write(0, {kLocate, 0, 1}) == 0);
  const auto id = daemon.wait_locate();
  REQUIRE(id == 1);
  REQUIRE(!plc.run(kLocate, 0, 2).empty());  // BUSY: 1 still runs
  LocateOutcome o;
  o.request_id = 1;
  o.status = PlcStatus::kCameraError;
  server.set_camera_error(true);
  server.publish_outcome(o);
  REQUIRE(!plc.run(kLocate, 0, 3).empty());  // CAMERA_ERROR at once
  server.stop();
  const auto answered = daemon.answered();
  REQUIRE(answered.size() == 2);
  CHECK(answered[0].request_id == 2);
  CHECK(answered[0].status == PlcStatus::kBusy);
  CHECK(answered[1].request_id == 3);
  CHECK(answered[1].status == PlcStatus::kCameraError);
}

TEST_CASE("server: reconfigure keeps the register image and re-encodes it", "[protocol]") {
  FakeDaemon daemon;
  PlcServer server(protocol::test::loopback_options(), daemon);
  REQUIRE(server.start());
  daemon.run_auto(server, 2);
  Client plc(server.bound_port());
  REQUIRE(!plc.run(kLocate, 0, 1).empty());
  const auto big = plc.run(kSelect, 1, 2);  // label 1: turned 90 deg about z
  REQUIRE(!big.empty());
  const auto label = test::make_label(1);
  CHECK(f32(big, reg::kCentroid, WordOrder::kBig) == Approx(label.centroid_mm[0]));
  CHECK(f32(big, reg::kEuler, WordOrder::kBig) == Approx(90).margin(1e-3));  // KUKA A

  SECTION("word order and rotation convention") {
    auto o = protocol::test::loopback_options();
    o.word_order = WordOrder::kLittle;
    o.rotation = RotationConvention::kFanucWPR;
    REQUIRE(server.reconfigure(o));
    const auto little = plc.read(100, 58);
    REQUIRE(little.size() == 58);
    CHECK(little[reg::kDoneId - 100] == 2);
    CHECK(decode_u32(&little[reg::kFrameSeq - 100], WordOrder::kLittle) == 1001);
    for (int i = 0; i < 3; ++i)
      CHECK(f32(little, static_cast<std::uint16_t>(reg::kCentroid + 2 * i), WordOrder::kLittle) ==
            Approx(label.centroid_mm[i]));
    CHECK(f32(little, reg::kLongSide, WordOrder::kLittle) == Approx(label.long_side_mm));
    // Fanuc W P R: the same turn is R (about z), W and P are 0.
    CHECK(f32(little, reg::kEuler, WordOrder::kLittle) == Approx(0).margin(1e-3));
    CHECK(f32(little, reg::kEuler + 4, WordOrder::kLittle) == Approx(90).margin(1e-3));
    // And what comes next is encoded the new way.
    const auto next = plc.run(kSelect, 0, 3);
    REQUIRE(!next.empty());
    CHECK(f32(next, reg::kCentroid + 2, WordOrder::kLittle) ==
          Approx(test::make_label(0).centroid_mm[1]));
  }

  SECTION("a new port: the old one is closed, the image is the same on the new one") {
    const int old_port = server.bound_port();
    auto o = protocol::test::loopback_options();
    o.listen = "::";  // dual-stack: IPv4 clients reach it
    REQUIRE(server.reconfigure(o));
    CHECK(server.bound_port() != old_port);
    CHECK(plc.read(100, 1).empty());
    Client moved(server.bound_port());
    REQUIRE(moved.connected());
    const auto r = moved.read(100, 58);
    REQUIRE(r.size() == 58);
    CHECK(r[reg::kDoneId - 100] == 2);
    CHECK(f32(r, reg::kCentroid, WordOrder::kBig) == Approx(label.centroid_mm[0]));
    CHECK(!moved.run(kLocate, 0, 4).empty());
  }

  SECTION("an allowlist without us closes the connection, refused options change nothing") {
    auto bad = protocol::test::loopback_options();
    bad.port = 70000;
    CHECK_FALSE(server.reconfigure(bad));
    bad = protocol::test::loopback_options();
    bad.allow = {"10.0.0.5/8"};  // bits outside the mask
    CHECK_FALSE(server.reconfigure(bad));
    CHECK(plc.read(100, 1).size() == 1);
    auto o = protocol::test::loopback_options();
    o.allow = {"10.1.2.3"};
    REQUIRE(server.reconfigure(o));
    CHECK(plc.read(100, 1).empty());
    Client refused(server.bound_port());
    CHECK((!refused.connected() || refused.read(100, 1).empty()));
    CHECK(server.counters().rejected >= 1);
  }
  daemon.stop_auto();
}
