// SPDX-License-Identifier: Apache-2.0
// The files driver decodes PNG with libpng itself (drivers/png_decoder.hpp): every colour type,
// bit depth and interlacing a PNG writer may choose gives the pixels cv::imread gives, and a
// broken file a reason.
#include <png.h>

#include <catch2/catch.hpp>
#include <csetjmp>
#include <cstdint>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "drivers/image_file.hpp"
#include "temp_dir.hpp"

using labelpose::drivers::read_image_file;

namespace {

struct PngKind {
  const char* name;
  int color_type;
  int bit_depth;
  bool interlaced;
};

// Sample values for the channel `c` of pixel (x, y) at `bit_depth` bits: a pattern that uses the
// whole range, differs between channels and has no two neighbours alike.
unsigned sample(int x, int y, int c, int bit_depth) {
  const unsigned max = (1u << bit_depth) - 1;
  return (static_cast<unsigned>(x * 37 + y * 101 + c * 53) * 2654435761u >> 7) % (max + 1);
}

// libpng's calls, in a function of their own: libpng leaves by longjmp on an error, and nothing
// here lives across it.
bool write_all(png_structp png, png_infop info, std::FILE* f, const PngKind& kind, int width,
               int height, png_bytep* rows, png_colorp palette) {
  if (setjmp(png_jmpbuf(png)) != 0) return false;
  png_init_io(png, f);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height),
               kind.bit_depth, kind.color_type,
               kind.interlaced ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  if (kind.color_type == PNG_COLOR_TYPE_PALETTE) {
    png_byte alpha[2] = {0, 128};
    png_set_PLTE(png, info, palette, 16);
    png_set_tRNS(png, info, alpha, 2, nullptr);
  }
  png_write_info(png, info);
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  return true;
}

// Writes a `width` x `height` PNG of `kind` with libpng, the writer most tools use. A palette
// image has 16 colours, a tRNS chunk on two of them.
bool write_png(const std::string& path, const PngKind& kind, int width, int height) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return false;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  const int channels = kind.color_type == PNG_COLOR_TYPE_RGB          ? 3
                       : kind.color_type == PNG_COLOR_TYPE_RGB_ALPHA  ? 4
                       : kind.color_type == PNG_COLOR_TYPE_GRAY_ALPHA ? 2
                                                                      : 1;
  const int bytes_per_sample = kind.bit_depth == 16 ? 2 : 1;
  std::vector<std::uint8_t> pixels(static_cast<size_t>(width) * height * channels *
                                   bytes_per_sample);
  std::vector<png_bytep> rows(height);
  const int row_bytes = (width * channels * kind.bit_depth + 7) / 8;
  for (int y = 0; y < height; ++y) {
    png_bytep row = pixels.data() + static_cast<size_t>(y) * row_bytes;
    rows[y] = row;
    if (kind.bit_depth < 8) {
      for (int x = 0; x < width; ++x) {
        const int bit = x * kind.bit_depth;
        row[bit / 8] |= static_cast<std::uint8_t>(sample(x, y, 0, kind.bit_depth)
                                                  << (8 - kind.bit_depth - bit % 8));
      }
      continue;
    }
    for (int x = 0; x < width; ++x) {
      for (int c = 0; c < channels; ++c) {
        const unsigned v = kind.color_type == PNG_COLOR_TYPE_PALETTE
                               ? sample(x, y, c, 4)
                               : sample(x, y, c, kind.bit_depth);
        const size_t at = (static_cast<size_t>(x) * channels + c) * bytes_per_sample;
        if (bytes_per_sample == 2) {
          row[at] = static_cast<std::uint8_t>(v >> 8);
          row[at + 1] = static_cast<std::uint8_t>(v);
        } else {
          row[at] = static_cast<std::uint8_t>(v);
        }
      }
    }
  }
  png_color palette[16];
  for (int i = 0; i < 16; ++i) {
    palette[i] = {static_cast<png_byte>(sample(i, 0, 0, 8)),
                  static_cast<png_byte>(sample(i, 0, 1, 8)),
                  static_cast<png_byte>(sample(i, 0, 2, 8))};
  }
  const bool ok = write_all(png, info, f, kind, width, height, rows.data(), palette);
  png_destroy_write_struct(&png, &info);
  std::fclose(f);
  return ok;
}

}  // namespace

TEST_CASE("files: PNG of every colour type, depth and interlacing decodes as imread does",
          "[drivers]") {
  labelpose::test::TempDir dir;
  const PngKind kinds[] = {
      {"gray 8", PNG_COLOR_TYPE_GRAY, 8, false},
      {"gray 16", PNG_COLOR_TYPE_GRAY, 16, false},
      {"gray 1", PNG_COLOR_TYPE_GRAY, 1, false},
      {"gray 4 interlaced", PNG_COLOR_TYPE_GRAY, 4, true},
      {"gray 8 interlaced", PNG_COLOR_TYPE_GRAY, 8, true},
      {"gray+alpha 8", PNG_COLOR_TYPE_GRAY_ALPHA, 8, false},
      {"rgb 8", PNG_COLOR_TYPE_RGB, 8, false},
      {"rgb 16 interlaced", PNG_COLOR_TYPE_RGB, 16, true},
      {"rgba 8", PNG_COLOR_TYPE_RGB_ALPHA, 8, false},
      {"rgba 16", PNG_COLOR_TYPE_RGB_ALPHA, 16, false},
      {"palette 8 with tRNS", PNG_COLOR_TYPE_PALETTE, 8, false},
  };
  for (const PngKind& kind : kinds) {
    INFO(kind.name);
    const std::string path = dir.str("image.png");
    REQUIRE(write_png(path, kind, 29, 17));
    for (const int mode : {cv::IMREAD_GRAYSCALE, cv::IMREAD_COLOR}) {
      INFO((mode == cv::IMREAD_COLOR ? "as colour" : "as gray"));
      std::string why;
      const cv::Mat ours = read_image_file(path, mode, why);
      const cv::Mat direct = cv::imread(path, mode);
      REQUIRE(why.empty());
      REQUIRE(!direct.empty());
      REQUIRE(ours.type() == direct.type());
      REQUIRE(ours.size() == direct.size());
      CHECK(cv::norm(ours, direct, cv::NORM_INF) == 0);
    }
  }
}

TEST_CASE("files: a PNG cut short or with a broken chunk gives libpng's reason", "[drivers]") {
  labelpose::test::TempDir dir;
  const std::string path = dir.str("image.png");
  REQUIRE(write_png(path, {"rgb 8", PNG_COLOR_TYPE_RGB, 8, false}, 64, 48));
  std::vector<std::uint8_t> bytes;
  {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    REQUIRE(f != nullptr);
    int c;
    while ((c = std::fgetc(f)) != EOF) bytes.push_back(static_cast<std::uint8_t>(c));
    std::fclose(f);
  }
  const auto write = [&](const std::vector<std::uint8_t>& b) {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    std::fwrite(b.data(), 1, b.size(), f);
    std::fclose(f);
  };
  SECTION("cut in the middle of its pixel data") {
    write({bytes.begin(), bytes.begin() + static_cast<long>(bytes.size() / 2)});
    std::string why;
    CHECK(read_image_file(path, cv::IMREAD_GRAYSCALE, why).empty());
    CHECK(why.find("its PNG data cannot be decoded") != std::string::npos);
  }
  SECTION("one byte of the header chunk changed, so its CRC fails") {
    std::vector<std::uint8_t> b = bytes;
    b[28] ^= 0x01;  // IHDR's interlace method byte: covered by the chunk's CRC
    write(b);
    std::string why;
    CHECK(read_image_file(path, cv::IMREAD_COLOR, why).empty());
    CHECK(why.find("its PNG data cannot be decoded") != std::string::npos);
    CHECK(why.find("CRC") != std::string::npos);
  }
}
