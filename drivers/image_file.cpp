// SPDX-License-Identifier: Apache-2.0
// read_image_file: the file read whole, its header checked, then decoded: PNG with libpng, the
// other formats with OpenCV's codecs (drivers/image_codecs.hpp).
#include "drivers/image_file.hpp"

#include <filesystem>
#include <fstream>
#include <new>
#include <opencv2/imgcodecs.hpp>  // IMREAD_* only; the codecs are in drivers/image_codecs.hpp
#include <system_error>
#include <thread>
#include <variant>
#include <vector>

#include "drivers/image_codecs.hpp"
#include "drivers/image_header.hpp"
#include "drivers/png_decoder.hpp"

namespace labelpose::drivers {

namespace {

// The whole file, or nothing with the reason in `why`. A file larger than any image read is
// refused before it is read.
std::vector<std::uint8_t> read_file(const std::string& path, std::string& why) {
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(path, ec);
  if (ec) {
    why = ec.message();
    return {};
  }
  if (bytes > kMaxImageFileBytes) {
    why = "it holds " + std::to_string(bytes) + " bytes, more than an image file may (" +
          std::to_string(kMaxImageFileBytes) + ")";
    return {};
  }
  std::vector<std::uint8_t> data(bytes);
  std::ifstream in(path, std::ios::binary);
  if (!in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(bytes))) {
    why = "cannot read it";
    return {};
  }
  return data;
}

}  // namespace

cv::Mat read_image_file(const std::string& path, int imread_mode, std::string& why) {
  why.clear();
  const std::vector<std::uint8_t> data = read_file(path, why);
  if (!why.empty()) return {};
  const auto header = read_image_header(data);
  if (const auto* e = std::get_if<std::string>(&header)) {
    why = *e;
    return {};
  }
  const auto& h = std::get<ImageHeader>(header);
  if (h.width == 0 || h.height == 0 || h.width * h.height > kMaxImagePixels) {
    why = "its " + h.format + " header says " + std::to_string(h.width) + " x " +
          std::to_string(h.height) + " pixels; images of 1 to " + std::to_string(kMaxImagePixels) +
          " pixels are read";
    return {};
  }
  if (h.format == "PNG" &&
      (imread_mode == cv::IMREAD_GRAYSCALE || imread_mode == cv::IMREAD_COLOR)) {
    return decode_png(data, static_cast<std::uint32_t>(h.width),
                      static_cast<std::uint32_t>(h.height), imread_mode == cv::IMREAD_COLOR, why);
  }
  // The module turns OpenCV's exceptions and std::bad_alloc into a reason: in the daemon either
  // would end the camera thread.
  cv::Mat image = decode_with_opencv(data, imread_mode, why);
  if (image.empty()) why = "its " + h.format + " data cannot be decoded (" + why + ")";
  return image;
}

ImageFilePair read_image_file_pair(const std::string& left_path, const std::string& right_path,
                                   int imread_mode) {
  ImageFilePair pair;
  const auto read_right = [&] {
    pair.right = read_image_file(right_path, imread_mode, pair.right_why);
  };
  std::thread right_reader;
  try {
    right_reader = std::thread(read_right);
  } catch (const std::system_error&) {
    read_right();
  }
  pair.left = read_image_file(left_path, imread_mode, pair.left_why);
  if (right_reader.joinable()) right_reader.join();
  return pair;
}

}  // namespace labelpose::drivers
