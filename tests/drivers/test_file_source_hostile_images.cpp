// SPDX-License-Identifier: Apache-2.0
// The files driver on image files that once crashed it (tests/fuzz/fuzz_image finds).
#include <catch2/catch.hpp>
#include <cstdint>
#include <fstream>
#include <variant>
#include <vector>

#include "drivers/file_source.hpp"
#include "temp_dir.hpp"

using namespace labelpose::drivers;

namespace {

void write_bytes(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

/// A Sun raster header (big-endian words) of `width` x 16, 8 bits, then a few pixel bytes.
std::vector<std::uint8_t> sun_raster(std::uint32_t width) {
  std::vector<std::uint8_t> b;
  for (const std::uint32_t word : {0x59a66a95u, width, 16u, 8u, 0u, 1u, 0u, 0u})
    for (int shift = 24; shift >= 0; shift -= 8)
      b.push_back(static_cast<std::uint8_t>(word >> shift));
  b.insert(b.end(), 64, 0x3d);
  return b;
}

}  // namespace

TEST_CASE("files: an image whose header exceeds OpenCV's limits fails the grab with kIo",
          "[drivers]") {
  labelpose::test::TempDir dir;
  // fuzz_image's find: cv::imread throws for a width beyond CV_IO_MAX_IMAGE_WIDTH instead of
  // returning an empty Mat; the exception ended the daemon's camera thread.
  write_bytes(dir.str("left.ras"), sun_raster(0x2c000018u));
  write_bytes(dir.str("right.ras"), sun_raster(24));
  FileSourceOptions options;
  options.left.glob = dir.str("left.ras");
  options.right.glob = dir.str("right.ras");
  FileSource source(options);
  REQUIRE(source.open().empty());
  REQUIRE(source.start().empty());
  const GrabResult r = source.grab(std::chrono::milliseconds(100));
  REQUIRE(std::holds_alternative<GrabError>(r));
  const auto& e = std::get<GrabError>(r);
  CHECK(e.code == GrabErrorCode::kIo);
  CHECK_THAT(e.message, Catch::Contains(dir.str("left.ras")));
  CHECK_THAT(e.message, Catch::Contains("CV_IO_MAX_IMAGE_WIDTH"));
  // The source keeps serving: the next pair is read again (and fails the same way).
  CHECK(std::holds_alternative<GrabError>(source.grab(std::chrono::milliseconds(100))));
}
