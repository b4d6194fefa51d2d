// SPDX-License-Identifier: Apache-2.0
// Fuzz target: camera buffers (width, height, GenICam pixel format, bytes as a GigE Vision or
// USB3 Vision camera delivers them) through drivers::convert_pixels, the Aravis driver's decoder.
// The first 6 bytes are the header a camera controls: width and height (1..256 each, from one
// byte each plus one), the pixel format (one of ours or any 32-bit value) and gray/BGR output.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "drivers/pixel_conversion.hpp"

namespace {

void require(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz_pixels: broken rule: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace pfnc = labelpose::drivers::pfnc;
  if (size < 6) return 0;
  const int width = data[0] + 1;
  const int height = data[1] + 1;
  const std::uint32_t formats[] = {pfnc::kMono8,    pfnc::kBayerGR8, pfnc::kBayerRG8,
                                   pfnc::kBayerGB8, pfnc::kBayerBG8, pfnc::kRGB8};
  const std::uint32_t any = (std::uint32_t{data[2]} << 24) | (std::uint32_t{data[3]} << 16) |
                            (std::uint32_t{data[4]} << 8) | data[5];
  const std::uint32_t format = (data[2] & 0x80) ? any : formats[data[3] % 6];
  const bool bgr = (data[4] & 1) != 0;
  std::string error;
  // A zero-length payload arrives as a null pointer from some streams.
  const void* pixels = size > 6 ? static_cast<const void*>(data + 6) : nullptr;
  const cv::Mat out =
      labelpose::drivers::convert_pixels(pixels, size - 6, width, height, format, bgr, error);
  if (out.empty()) {
    require(!error.empty(), "an empty image without an error");
    return 0;
  }
  require(out.cols == width && out.rows == height, "the image size is not the buffer's");
  require(out.type() == (bgr ? CV_8UC3 : CV_8UC1), "the image type is not the one asked for");
  return 0;
}
