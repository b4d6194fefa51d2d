// SPDX-License-Identifier: Apache-2.0
// The files driver on image files that once crashed it or made it allocate gigabytes
// (tests/fuzz/fuzz_image finds), and on headers that claim more than it reads.
#include <catch2/catch.hpp>
#include <cstdint>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <variant>
#include <vector>

#include "drivers/file_source.hpp"
#include "drivers/image_file.hpp"
#include "grab_ok.hpp"
#include "temp_dir.hpp"

using namespace labelpose::drivers;
using Bytes = std::vector<std::uint8_t>;

namespace {

void write_bytes(const std::string& path, const Bytes& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

void put_be(Bytes& b, std::size_t at, std::uint32_t v, int n) {
  for (int i = 0; i < n; ++i) b[at + i] = static_cast<std::uint8_t>(v >> (8 * (n - 1 - i)));
}
void put_le(Bytes& b, std::size_t at, std::uint32_t v, int n) {
  for (int i = 0; i < n; ++i) b[at + i] = static_cast<std::uint8_t>(v >> (8 * i));
}

/// A Sun raster header (big-endian words) of `width` x `height`, 8 bits, then a few pixel bytes.
Bytes sun_raster(std::uint32_t width, std::uint32_t height) {
  Bytes b(32);
  const std::uint32_t words[] = {0x59a66a95u, width, height, 8u, 0u, 1u, 0u, 0u};
  for (int i = 0; i < 8; ++i) put_be(b, 4 * i, words[i], 4);
  b.insert(b.end(), 64, 0x3d);
  return b;
}

Bytes encode(const std::string& ext, const cv::Mat& image) {
  Bytes b;
  REQUIRE(cv::imencode(ext, image, b));
  return b;
}

/// A grab of the pair (`left`, a good right image) fails with kIo naming `left` and saying
/// `says`; the source keeps serving: the next grab of the same pair fails the same way.
void require_refused(const labelpose::test::TempDir& dir, const std::string& left,
                     const Bytes& bytes, const std::string& says) {
  write_bytes(dir.str(left), bytes);
  write_bytes(dir.str("right.png"), encode(".png", cv::Mat(16, 24, CV_8UC1, cv::Scalar(90))));
  FileSourceOptions options;
  options.left.glob = dir.str(left);
  options.right.glob = dir.str("right.png");
  FileSource source(options);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  for (int round = 0; round < 2; ++round) {
    const GrabResult r = source.grab(std::chrono::milliseconds(100));
    REQUIRE(std::holds_alternative<GrabError>(r));
    const auto& e = std::get<GrabError>(r);
    CHECK(e.code == GrabErrorCode::kIo);
    CHECK_THAT(e.message, Catch::Contains(dir.str(left)));
    CHECK_THAT(e.message, Catch::Contains(says));
  }
}

}  // namespace

TEST_CASE("files: fuzz_image's finds fail the grab with kIo and the source keeps serving",
          "[drivers]") {
  labelpose::test::TempDir dir;
  // cv::imread threw for a width beyond CV_IO_MAX_IMAGE_WIDTH; the exception ended the camera
  // thread.
  require_refused(dir, "wide.ras", sun_raster(0x2c000018u, 16), "not PNG, JPEG, TIFF, BMP or PNM");
  // 1560 x 524304 is within OpenCV's bound of 2^30 pixels: cv::imread allocated 2.4 GB for it
  // in colour, from these 44 bytes (libFuzzer's out-of-memory find at stop 14's CI run).
  Bytes tall = sun_raster(1560, 0x00080010u);
  tall.resize(44);
  require_refused(dir, "tall.ras", tall, "not PNG, JPEG, TIFF, BMP or PNM");
  require_refused(dir, "text.png", Bytes{'h', 'e', 'l', 'l', 'o'}, "not PNG, JPEG, TIFF");
}

TEST_CASE("files: a header beyond kMaxImagePixels fails the grab with kIo, in every format read",
          "[drivers]") {
  labelpose::test::TempDir dir;
  // 20000 x 20000 is 400 M pixels, three times the limit; each header is a real encoder's file
  // with its size fields rewritten, so only the size is wrong.
  const cv::Mat gray(16, 24, CV_8UC1, cv::Scalar(90));
  static_assert(std::uint64_t{20000} * 20000 > kMaxImagePixels);
  const std::string says = "header says 20000 x 20000 pixels";

  Bytes png = encode(".png", gray);
  put_be(png, 16, 20000, 4);
  put_be(png, 20, 20000, 4);
  require_refused(dir, "big.png", png, "PNG " + says);

  Bytes jpg = encode(".jpg", gray);
  std::size_t sof = 2;
  while (sof + 8 < jpg.size() && !(jpg[sof] == 0xFF && jpg[sof + 1] == 0xC0)) ++sof;
  REQUIRE(sof + 8 < jpg.size());  // the encoder's baseline frame header
  put_be(jpg, sof + 5, 20000, 2);
  put_be(jpg, sof + 7, 20000, 2);
  require_refused(dir, "big.jpg", jpg, "JPEG " + says);

  Bytes bmp = encode(".bmp", gray);
  put_le(bmp, 18, 20000, 4);
  put_le(bmp, 22, static_cast<std::uint32_t>(-20000), 4);  // negative: rows top-down
  require_refused(dir, "big.bmp", bmp, "BMP " + says);

  const std::string pgm = "P5\n# a comment\n20000 20000\n255\n";
  require_refused(dir, "big.pgm", Bytes(pgm.begin(), pgm.end()), "PNM " + says);

  // Little-endian TIFF: one directory at offset 8 with ImageWidth (LONG) and ImageLength (SHORT).
  Bytes tif(8 + 2 + 2 * 12 + 4, 0);
  tif[0] = tif[1] = 'I';
  put_le(tif, 2, 42, 2);
  put_le(tif, 4, 8, 4);
  put_le(tif, 8, 2, 2);
  const std::uint32_t entries[2][3] = {{256, 4, 20000}, {257, 3, 20000}};
  for (int i = 0; i < 2; ++i) {
    const std::size_t e = 10 + 12 * static_cast<std::size_t>(i);
    put_le(tif, e, entries[i][0], 2);
    put_le(tif, e + 2, entries[i][1], 2);
    put_le(tif, e + 4, 1, 4);
    put_le(tif, e + 8, entries[i][2], entries[i][1] == 3 ? 2 : 4);
  }
  require_refused(dir, "big.tiff", tif, "TIFF " + says);

  png = encode(".png", gray);
  put_be(png, 16, 0, 4);
  require_refused(dir, "empty.png", png, "PNG header says 0 x 16 pixels");
  png.resize(20);
  require_refused(dir, "short.png", png, "PNG header is cut short");
}

TEST_CASE("files: every format the header check reads decodes as before", "[drivers]") {
  labelpose::test::TempDir dir;
  cv::Mat color(23, 37, CV_8UC3);
  cv::randu(color, 0, 255);
  for (const std::string ext : {".png", ".jpg", ".tiff", ".bmp", ".ppm", ".pgm"}) {
    INFO(ext);
    cv::Mat written = color;
    if (ext == ".pgm") cv::extractChannel(color, written, 1);
    write_bytes(dir.str("left" + ext), encode(ext, written));
    write_bytes(dir.str("right" + ext), encode(ext, written));
    for (const bool as_color : {false, true}) {
      FileSourceOptions options;
      options.left.glob = dir.str("left" + ext);
      options.right.glob = dir.str("right" + ext);
      options.color = as_color;
      FileSource source(options);
      REQUIRE(source.open().empty());
      REQUIRE(source.start().empty());
      const StereoFrame f = labelpose::test::grab_ok(source);
      CHECK(f.left.image.size() == cv::Size(37, 23));
      CHECK(f.left.image.type() == (as_color ? CV_8UC3 : CV_8UC1));
      // Lossless formats give back the very pixels imread gives.
      if (ext != ".jpg") {
        const cv::Mat direct =
            cv::imread(dir.str("left" + ext), as_color ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
        CHECK(cv::norm(f.left.image, direct, cv::NORM_INF) == 0);
      }
    }
  }
}
