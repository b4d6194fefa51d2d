// SPDX-License-Identifier: Apache-2.0
// take_pair() and convert_pixels(): the camera-independent parts of the Aravis driver.
#include <catch2/catch.hpp>
#include <opencv2/imgproc.hpp>

#include "drivers/frame_pairing.hpp"
#include "drivers/pixel_conversion.hpp"

namespace ld = labelpose::drivers;

namespace {

std::deque<ld::CameraFrame> frames(std::initializer_list<std::int64_t> timestamps_ms) {
  std::deque<ld::CameraFrame> q;
  std::uint64_t id = 0;
  for (const auto t : timestamps_ms) {
    ld::CameraFrame f;
    f.frame_id = ++id;
    f.timestamp_ns = t * 1'000'000;
    q.push_back(f);
  }
  return q;
}

constexpr std::int64_t kTol = 2'000'000;  // 2 ms

}  // namespace

TEST_CASE("pairing: oldest matching pair first and unmatched older frames dropped") {
  auto left = frames({0, 40, 80, 120});
  auto right = frames({41, 79, 200});  // the right frame at 0 ms was lost
  std::uint64_t dropped = 0;
  auto p = ld::take_pair(left, right, kTol, ld::PairPolicy::kOldest, dropped);
  REQUIRE(p);
  CHECK(p->left.timestamp_ns == 40'000'000);
  CHECK(p->right.timestamp_ns == 41'000'000);
  CHECK(dropped == 1);  // left at 0 ms
  p = ld::take_pair(left, right, kTol, ld::PairPolicy::kOldest, dropped);
  REQUIRE(p);
  CHECK(p->left.timestamp_ns == 80'000'000);
  CHECK(p->right.timestamp_ns == 79'000'000);
  // 120 has no partner (yet): nothing is paired and nothing removed.
  p = ld::take_pair(left, right, kTol, ld::PairPolicy::kOldest, dropped);
  CHECK_FALSE(p);
  CHECK(left.size() == 1);
  CHECK(right.size() == 1);
}

TEST_CASE("pairing: newest matching pair for freerun and stale ones dropped") {
  auto left = frames({0, 50, 100, 150});
  auto right = frames({1, 51, 101, 170});
  std::uint64_t dropped = 0;
  auto p = ld::take_pair(left, right, kTol, ld::PairPolicy::kNewest, dropped);
  REQUIRE(p);
  CHECK(p->left.timestamp_ns == 100'000'000);
  CHECK(p->right.timestamp_ns == 101'000'000);
  CHECK(dropped == 4);
  CHECK(left.size() == 1);   // 150 stays for a later right frame
  CHECK(right.size() == 1);  // 170 too
}

TEST_CASE("pairing: nothing within tolerance gives no pair") {
  auto left = frames({0, 10});
  auto right = frames({5, 15});
  std::uint64_t dropped = 0;
  CHECK_FALSE(ld::take_pair(left, right, kTol, ld::PairPolicy::kNewest, dropped));
  CHECK_FALSE(ld::take_pair(left, right, kTol, ld::PairPolicy::kOldest, dropped));
  CHECK(dropped == 0);
  auto empty = frames({});
  CHECK_FALSE(ld::take_pair(left, empty, kTol, ld::PairPolicy::kOldest, dropped));
}

TEST_CASE("pixels: GenICam Bayer patterns demosaic to the right colours") {
  // A flat scene of B=40, G=120, R=220, mosaicked by hand for each GenICam pattern.
  const cv::Vec3b bgr(40, 120, 220);
  struct Case {
    std::uint32_t format;
    const char* pattern;  // top-left 2x2, GenICam order
  } cases[] = {{ld::pfnc::kBayerRG8, "RGGB"},
               {ld::pfnc::kBayerBG8, "BGGR"},
               {ld::pfnc::kBayerGR8, "GRBG"},
               {ld::pfnc::kBayerGB8, "GBRG"}};
  for (const auto& c : cases) {
    cv::Mat raw(8, 8, CV_8UC1);
    for (int y = 0; y < 8; ++y) {
      for (int x = 0; x < 8; ++x) {
        const char ch = c.pattern[(y % 2) * 2 + x % 2];
        raw.at<unsigned char>(y, x) = ch == 'B' ? bgr[0] : ch == 'G' ? bgr[1] : bgr[2];
      }
    }
    std::string error;
    const cv::Mat out =
        ld::convert_pixels(raw.data, raw.total(), 8, 8, c.format, /*bgr=*/true, error);
    INFO(c.pattern);
    REQUIRE(error.empty());
    REQUIRE(out.type() == CV_8UC3);
    const cv::Vec3b centre = out.at<cv::Vec3b>(4, 4);
    for (int k = 0; k < 3; ++k) CHECK(std::abs(centre[k] - bgr[k]) <= 2);
    const cv::Mat gray = ld::convert_pixels(raw.data, raw.total(), 8, 8, c.format, false, error);
    REQUIRE(gray.type() == CV_8UC1);
  }
}

TEST_CASE("pixels: RGB8 to BGR and Mono8 copies and bad input is an error") {
  const unsigned char rgb[6] = {200, 100, 50, 200, 100, 50};
  std::string error;
  cv::Mat out = ld::convert_pixels(rgb, sizeof rgb, 2, 1, ld::pfnc::kRGB8, true, error);
  REQUIRE(out.type() == CV_8UC3);
  CHECK(out.at<cv::Vec3b>(0, 1) == cv::Vec3b(50, 100, 200));
  unsigned char mono[4] = {1, 2, 3, 4};
  out = ld::convert_pixels(mono, sizeof mono, 2, 2, ld::pfnc::kMono8, false, error);
  mono[0] = 99;
  CHECK(out.at<unsigned char>(0, 0) == 1);  // a copy, not a view of the camera buffer
  CHECK(ld::convert_pixels(mono, 3, 2, 2, ld::pfnc::kMono8, false, error).empty());
  CHECK_THAT(error, Catch::Contains("too small"));
  CHECK(ld::convert_pixels(mono, 4, 2, 2, 0x01100003u, false, error).empty());
  CHECK_THAT(error, Catch::Contains("unsupported pixel format"));
}
