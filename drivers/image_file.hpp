// SPDX-License-Identifier: Apache-2.0
// Reading one image file as the files driver and the command line do: the header checked before
// anything is decoded (drivers/image_header.hpp says why), every failure a reason, never a throw.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

namespace labelpose::drivers {

/// The largest image decoded, by its header: 2^27 pixels (134 MP), above every sensor a
/// bin-picking rig uses, and small enough that decoding it in colour stays well under 1 GB. A
/// larger header is a corrupt or hostile file; decoding it could take gigabytes.
inline constexpr std::uint64_t kMaxImagePixels = std::uint64_t{1} << 27;
/// The largest image file read: 1 GiB, above an uncompressed 32-bit BMP of kMaxImagePixels.
inline constexpr std::uint64_t kMaxImageFileBytes = std::uint64_t{1} << 30;

/// The image at `path` decoded with `imread_mode` (cv::IMREAD_GRAYSCALE or cv::IMREAD_COLOR), or
/// an empty Mat with the reason in `why` ("its PNG header says 20000 x 20000 pixels; ...",
/// "it is not PNG, JPEG, TIFF, BMP or PNM, ...", "No such file or directory", ...). The file
/// must be PNG, JPEG, TIFF, BMP or PNM of 1 to kMaxImagePixels pixels. OpenCV's exceptions and
/// std::bad_alloc become a reason too.
cv::Mat read_image_file(const std::string& path, int imread_mode, std::string& why);

}  // namespace labelpose::drivers
