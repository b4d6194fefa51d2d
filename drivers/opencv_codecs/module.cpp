// SPDX-License-Identifier: Apache-2.0
// liblabelpose_opencv_codecs.so: OpenCV's imgcodecs behind drivers/codec_module.hpp's table,
// loaded by drivers/image_codecs.cpp the first time a program needs a format other than PNG.
#include <new>
#include <opencv2/imgcodecs.hpp>

#include "drivers/codec_module.hpp"

namespace {

bool decode(const std::uint8_t* data, std::size_t size, int imread_mode, cv::Mat& out,
            std::string& why) {
  try {
    const cv::Mat bytes(1, static_cast<int>(size), CV_8UC1, const_cast<std::uint8_t*>(data));
    out = cv::imdecode(bytes, imread_mode);
    if (out.empty()) why = "OpenCV cannot decode it";
    return !out.empty();
  } catch (const cv::Exception& e) {
    why = e.err;
  } catch (const std::bad_alloc&) {
    why = "out of memory while decoding";
  }
  out.release();
  return false;
}

bool encode(const char* ext, const cv::Mat& image, const std::vector<int>& params,
            std::vector<std::uint8_t>& out, std::string& why) {
  try {
    if (cv::imencode(ext, image, out, params)) return true;
    why = std::string("OpenCV cannot encode it as ") + ext;
  } catch (const cv::Exception& e) {
    why = e.err;
  } catch (const std::bad_alloc&) {
    why = "out of memory while encoding";
  }
  out.clear();
  return false;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) const labelpose::drivers::CodecTable*
labelpose_codec_table() {
  static const labelpose::drivers::CodecTable table{labelpose::drivers::kCodecModuleAbi, decode,
                                                    encode};
  return &table;
}
