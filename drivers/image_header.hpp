// SPDX-License-Identifier: Apache-2.0
// An image file's width and height, read from its header without decoding it, for the formats
// the files driver and the command line read: PNG, JPEG, TIFF, BMP and PNM (PBM/PGM/PPM).
//
// Written by hand because OpenCV 4.6 has no header-only read, and its own bound
// (OPENCV_IO_MAX_IMAGE_PIXELS, 2^30 pixels, read once when the library loads) lets a 44-byte Sun
// raster header make cv::imread allocate 2.4 GB (tests/fuzz/fuzz_image's find). libpng, libjpeg
// and libtiff could each read their own header, at the price of three more link dependencies for
// what is a few fixed fields per format.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <variant>

namespace labelpose::drivers {

struct ImageHeader {
  /// "PNG", "JPEG", "TIFF", "BMP" or "PNM".
  std::string format;
  std::uint64_t width = 0;
  std::uint64_t height = 0;
};

/// The header at the start of `bytes`, or why there is none: a format the files driver does not
/// read (recognised, as OpenCV recognises it, by the first bytes), or a header cut short.
/// A width or height of 0 is returned as read; the caller decides what it accepts.
std::variant<ImageHeader, std::string> read_image_header(std::span<const std::uint8_t> bytes);

}  // namespace labelpose::drivers
