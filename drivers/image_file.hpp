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

/// A stereo pair's two files, each read as read_image_file reads it, with its own reason.
struct ImageFilePair {
  cv::Mat left, right;
  std::string left_why, right_why;
};

/// Both files read at once, the right one on a thread of its own (one after the other where no
/// thread can be started): a 1280x960 PNG takes ~13 ms to inflate here.
ImageFilePair read_image_file_pair(const std::string& left_path, const std::string& right_path,
                                   int imread_mode);

}  // namespace labelpose::drivers
