// SPDX-License-Identifier: Apache-2.0
// convert_pixels(): GenICam Mono8 / RGB8 / Bayer*8 to OpenCV gray or BGR.
#include "drivers/pixel_conversion.hpp"

#include <opencv2/imgproc.hpp>

namespace labelpose::drivers {

namespace {

// OpenCV names a Bayer pattern by the second row's second and third pixels, GenICam by the
// first row's first two: GenICam RG (R G / G B) is OpenCV's BG, and so on.
int bayer_code(std::uint32_t pixel_format, bool bgr) {
  switch (pixel_format) {
    case pfnc::kBayerRG8:
      return bgr ? cv::COLOR_BayerBG2BGR : cv::COLOR_BayerBG2GRAY;
    case pfnc::kBayerBG8:
      return bgr ? cv::COLOR_BayerRG2BGR : cv::COLOR_BayerRG2GRAY;
    case pfnc::kBayerGR8:
      return bgr ? cv::COLOR_BayerGB2BGR : cv::COLOR_BayerGB2GRAY;
    case pfnc::kBayerGB8:
      return bgr ? cv::COLOR_BayerGR2BGR : cv::COLOR_BayerGR2GRAY;
    default:
      return -1;
  }
}

}  // namespace

cv::Mat convert_pixels(const void* data, std::size_t size, int width, int height,
                       std::uint32_t pixel_format, bool bgr, std::string& error) {
  if (width <= 0 || height <= 0 || data == nullptr) {
    error = "empty image";
    return {};
  }
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  const std::size_t bytes_per_pixel = pixel_format == pfnc::kRGB8 ? 3 : 1;
  if (size < pixels * bytes_per_pixel) {
    error = "buffer of " + std::to_string(size) + " bytes is too small for " +
            std::to_string(width) + "x" + std::to_string(height);
    return {};
  }
  // The camera's buffer goes back to the stream right after this call, so every path copies.
  auto* bytes = const_cast<void*>(data);  // cv::Mat header only; never written through
  cv::Mat out;
  if (pixel_format == pfnc::kMono8) {
    const cv::Mat src(height, width, CV_8UC1, bytes);
    if (bgr) {
      cv::cvtColor(src, out, cv::COLOR_GRAY2BGR);
    } else {
      out = src.clone();
    }
  } else if (pixel_format == pfnc::kRGB8) {
    const cv::Mat src(height, width, CV_8UC3, bytes);
    cv::cvtColor(src, out, bgr ? cv::COLOR_RGB2BGR : cv::COLOR_RGB2GRAY);
  } else if (const int code = bayer_code(pixel_format, bgr); code >= 0) {
    const cv::Mat src(height, width, CV_8UC1, bytes);
    cv::cvtColor(src, out, code);
  } else {
    char hex[16];
    std::snprintf(hex, sizeof hex, "0x%08x", pixel_format);
    error = std::string("unsupported pixel format ") + hex;
    return {};
  }
  return out;
}

}  // namespace labelpose::drivers
