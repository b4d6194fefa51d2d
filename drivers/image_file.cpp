// SPDX-License-Identifier: Apache-2.0
// read_image_file: the file read whole, its header checked, then cv::imdecode.
#include "drivers/image_file.hpp"

#include <filesystem>
#include <fstream>
#include <new>
#include <opencv2/imgcodecs.hpp>
#include <variant>
#include <vector>

#include "drivers/image_header.hpp"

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
  // cv::imdecode returns an empty Mat for most bad data but throws for some, and a decoder may
  // run out of memory; in the daemon either would end the camera thread.
  try {
    cv::Mat image = cv::imdecode(data, imread_mode);
    if (image.empty()) why = "its " + h.format + " data cannot be decoded";
    return image;
  } catch (const cv::Exception& e) {
    why = e.err;
  } catch (const std::bad_alloc&) {
    why = "out of memory while decoding";
  }
  return {};
}

}  // namespace labelpose::drivers
