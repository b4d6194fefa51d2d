// SPDX-License-Identifier: Apache-2.0
// decode_png: libpng's reading API, with the transforms that give cv::imdecode's pixels.
#include "drivers/png_decoder.hpp"

#include <png.h>

#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <new>
#include <vector>

namespace labelpose::drivers {

namespace {

struct Source {
  const std::uint8_t* data;
  std::size_t size;
  std::size_t at;
};

struct Failure {
  char text[200];
};

void read_bytes(png_structp png, png_bytep out, png_size_t n) {
  auto* s = static_cast<Source*>(png_get_io_ptr(png));
  if (n > s->size - s->at) png_error(png, "the data ends early");
  std::memcpy(out, s->data + s->at, n);
  s->at += n;
}

[[noreturn]] void on_error(png_structp png, png_const_charp message) {
  auto* f = static_cast<Failure*>(png_get_error_ptr(png));
  std::snprintf(f->text, sizeof f->text, "%s", message);
  png_longjmp(png, 1);
}

// libpng warns about ancillary chunks (a known-wrong sRGB profile, a bad time stamp, a CRC error
// in a text chunk, which it then skips); the pixels decode all the same, as cv::imdecode decodes
// them without a word.
void on_warning(png_structp /*png*/, png_const_charp /*message*/) {}

// libpng leaves by longjmp on an error, so each call of it happens in one of the two functions
// below, which make no object with a destructor: the image, its row pointers and the reader are
// the caller's. The first reads the header chunks (their CRCs checked) and sets the transforms;
// only then does the caller allocate the image, so that a corrupt header costs no allocation of
// the size it claims.
bool read_header(png_structp png, png_infop info, std::uint32_t width, std::uint32_t height,
                 int channels) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_info(png, info);
  if (png_get_image_width(png, info) != width || png_get_image_height(png, info) != height)
    png_error(png, "its size differs from the header read before");
  const int type = png_get_color_type(png, info);
  const int depth = png_get_bit_depth(png, info);
  const bool has_color = (type & PNG_COLOR_MASK_COLOR) != 0;
  if (depth == 16) png_set_strip_16(png);
  png_set_strip_alpha(png);
  if (type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (!has_color && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (channels == 3) {
    if (has_color) {
      png_set_bgr(png);
    } else {
      png_set_gray_to_rgb(png);
    }
  } else if (has_color) {
    png_set_rgb_to_gray(png, 1, 0.299, 0.587);
  }
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  if (png_get_rowbytes(png, info) != static_cast<png_size_t>(width) * channels)
    png_error(png, "its rows do not decode to the expected size");
  return true;
}

bool read_pixels(png_structp png, png_bytep* rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_image(png, rows);
  png_read_end(png, nullptr);
  return true;
}

}  // namespace

cv::Mat decode_png(std::span<const std::uint8_t> bytes, std::uint32_t width, std::uint32_t height,
                   bool color, std::string& why) {
  why.clear();
  const int channels = color ? 3 : 1;
  Source source{bytes.data(), bytes.size(), 0};
  Failure failure{};
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &failure, on_error, on_warning);
  png_infop info = png != nullptr ? png_create_info_struct(png) : nullptr;
  if (info == nullptr) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    why = "out of memory while decoding";
    return {};
  }
  png_set_read_fn(png, &source, read_bytes);
  cv::Mat image;
  std::vector<png_bytep> rows;
  bool ok = read_header(png, info, width, height, channels);
  if (ok) {
    try {
      image.create(static_cast<int>(height), static_cast<int>(width), CV_8UC(channels));
      rows.resize(height);
    } catch (const cv::Exception& e) {
      why = e.err;
    } catch (const std::bad_alloc&) {
      why = "out of memory while decoding";
    }
    if (!why.empty()) {
      png_destroy_read_struct(&png, &info, nullptr);
      return {};
    }
    for (std::uint32_t y = 0; y < height; ++y) rows[y] = image.ptr(static_cast<int>(y));
    ok = read_pixels(png, rows.data());
  }
  png_destroy_read_struct(&png, &info, nullptr);
  if (!ok) {
    why = std::string("its PNG data cannot be decoded (") + failure.text + ")";
    return {};
  }
  return image;
}

}  // namespace labelpose::drivers
