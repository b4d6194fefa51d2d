// SPDX-License-Identifier: Apache-2.0
// Conversion of a camera buffer (GenICam pixel format) to the gray or BGR image grab() delivers.
#pragma once

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

namespace labelpose::drivers {

/// GenICam PFNC codes of the formats we accept (the same values as Aravis's ARV_PIXEL_FORMAT_*).
namespace pfnc {
inline constexpr std::uint32_t kMono8 = 0x01080001u;
inline constexpr std::uint32_t kBayerGR8 = 0x01080008u;
inline constexpr std::uint32_t kBayerRG8 = 0x01080009u;
inline constexpr std::uint32_t kBayerGB8 = 0x0108000au;
inline constexpr std::uint32_t kBayerBG8 = 0x0108000bu;
inline constexpr std::uint32_t kRGB8 = 0x02180014u;
}  // namespace pfnc

/// Copies (and demosaics / converts) `width` x `height` pixels of `pixel_format` into a new
/// CV_8UC1 (`bgr == false`) or CV_8UC3 BGR image. Returns an empty Mat and sets `error` when
/// the format is not one of pfnc:: or `size` is too small.
cv::Mat convert_pixels(const void* data, std::size_t size, int width, int height,
                       std::uint32_t pixel_format, bool bgr, std::string& error);

}  // namespace labelpose::drivers
