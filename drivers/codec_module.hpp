// SPDX-License-Identifier: Apache-2.0
// The interface between drivers/image_codecs.cpp and the codec module it loads on first use
// (drivers/opencv_codecs/module.cpp): OpenCV's imgcodecs behind a table of functions.
//
// Why a module at all: Debian's libopencv_imgcodecs links GDAL, GDCM, OpenEXR and the like, 139
// shared libraries in all. Linking it into a program costs about 100 ms of dynamic loading and
// relocation at every start (docs/performance.md, "Process start"), which is most of what
// `labelpose detect` may take. PNG, the format the rig records and the command line is fed, is
// decoded with libpng directly (drivers/png_decoder.hpp); every other format and every encoding
// goes through this module, loaded the first time one is needed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace labelpose::drivers {

/// Bumped whenever CodecTable changes: a module from another build is refused, not called.
inline constexpr int kCodecModuleAbi = 1;
/// The module's file name. Programs load it by its full path, from their own directory
/// (/proc/self/exe) and the relative path to <libdir>/labelpose that CMake computed:
/// ../lib/labelpose with the default prefix, in the build tree and installed alike. Not through
/// RUNPATH: under ASan and TSan the sanitizer's runtime makes the dlopen call, and the loader
/// then searches the runtime's paths, not the program's.
inline constexpr const char* kCodecModuleFile = "liblabelpose_opencv_codecs.so";
/// The one symbol the module exports: `const CodecTable* labelpose_codec_table()`.
inline constexpr const char* kCodecModuleSymbol = "labelpose_codec_table";

struct CodecTable {
  int abi = 0;
  /// cv::imdecode of `size` bytes with `imread_mode`; false with `why` set when it gives nothing
  /// or throws (OpenCV's exceptions and std::bad_alloc never leave the module).
  bool (*decode)(const std::uint8_t* data, std::size_t size, int imread_mode, cv::Mat& out,
                 std::string& why) = nullptr;
  /// cv::imencode to the format of `ext` (".png", ".jpg", ...) with OpenCV's `params`.
  bool (*encode)(const char* ext, const cv::Mat& image, const std::vector<int>& params,
                 std::vector<std::uint8_t>& out, std::string& why) = nullptr;
};

}  // namespace labelpose::drivers
