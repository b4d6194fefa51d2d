// SPDX-License-Identifier: Apache-2.0
// read_image_header on what real encoders write: OpenCV's, through libpng, libjpeg, libtiff and
// its own BMP and PNM writers.
#include <catch2/catch.hpp>
#include <cstdint>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <variant>
#include <vector>

#include "drivers/image_header.hpp"

using labelpose::drivers::ImageHeader;
using labelpose::drivers::read_image_header;

TEST_CASE("image header: the size of each format's real file, gray and colour", "[drivers]") {
  const struct {
    const char* ext;
    const char* format;
  } formats[] = {{".png", "PNG"}, {".jpg", "JPEG"}, {".tiff", "TIFF"},
                 {".bmp", "BMP"}, {".pgm", "PNM"},  {".ppm", "PNM"}};
  for (const auto& f : formats) {
    for (const int type : {CV_8UC1, CV_8UC3}) {
      if (std::string(f.ext) == ".pgm" && type == CV_8UC3) continue;
      if (std::string(f.ext) == ".ppm" && type == CV_8UC1) continue;
      INFO(f.ext << " with " << CV_MAT_CN(type) << " channel(s)");
      const cv::Mat image(23, 37, type, cv::Scalar::all(120));
      std::vector<std::uint8_t> bytes;
      REQUIRE(cv::imencode(f.ext, image, bytes));
      const auto header = read_image_header(bytes);
      REQUIRE(std::holds_alternative<ImageHeader>(header));
      const auto& h = std::get<ImageHeader>(header);
      CHECK(h.format == f.format);
      CHECK(h.width == 37);
      CHECK(h.height == 23);
    }
  }
}

TEST_CASE("image header: a JPEG's segments before its frame header are skipped", "[drivers]") {
  // SOI, a 6-byte APP0 segment, a fill byte, then a progressive frame header (SOF2) for
  // 300 x 200 (height first).
  const std::vector<std::uint8_t> jpeg = {0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x06, 'J',  'F',
                                          'I',  'F',  0xFF, 0xFF, 0xC2, 0x00, 0x0B, 0x08,
                                          0x00, 0xC8, 0x01, 0x2C, 0x01, 0x01, 0x11, 0x00};
  const auto header = read_image_header(jpeg);
  REQUIRE(std::holds_alternative<ImageHeader>(header));
  CHECK(std::get<ImageHeader>(header).width == 300);
  CHECK(std::get<ImageHeader>(header).height == 200);

  // The scan starts (SOS) before any frame header: no size to read.
  std::vector<std::uint8_t> no_frame = {0xFF, 0xD8, 0xFF, 0xDA, 0x00, 0x02};
  const auto none = read_image_header(no_frame);
  REQUIRE(std::holds_alternative<std::string>(none));
  CHECK_THAT(std::get<std::string>(none), Catch::Contains("no frame header"));
}
