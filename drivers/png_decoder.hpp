// SPDX-License-Identifier: Apache-2.0
// PNG decoding with libpng itself, so that reading the rig's recordings does not need OpenCV's
// imgcodecs and the 139 libraries it loads (drivers/codec_module.hpp says why that matters).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <string>

namespace labelpose::drivers {

/// The PNG in `bytes`, `width` x `height` as its header says (drivers/image_header.hpp read it and
/// the caller checked it), as 8-bit gray (`color` false) or BGR. The pixels are those
/// cv::imdecode gives with IMREAD_GRAYSCALE or IMREAD_COLOR: 16-bit samples keep their high byte,
/// alpha is dropped, palettes and low bit depths are expanded, and colour becomes gray with
/// weights 0.299, 0.587, 0.114. Corrupt or truncated data gives an empty Mat and libpng's reason
/// in `why`.
cv::Mat decode_png(std::span<const std::uint8_t> bytes, std::uint32_t width, std::uint32_t height,
                   bool color, std::string& why);

}  // namespace labelpose::drivers
