// SPDX-License-Identifier: Apache-2.0
// liblabelpose_opencv_codecs.so: OpenCV's imgcodecs behind drivers/codec_module.hpp's table,
// loaded by drivers/image_codecs.cpp the first time a program needs a format other than PNG.
#include <new>
#include <opencv2/imgcodecs.hpp>

#include "drivers/codec_module.hpp"

namespace {

// `f` with OpenCV's exceptions and std::bad_alloc turned into false and a reason: neither may
// cross into the programs, whose camera and HTTP threads would end.
template <typename F>
bool guarded(const char* doing, std::string& why, F&& f) {
  try {
    return f();
  } catch (const cv::Exception& e) {
    why = e.err;
  } catch (const std::bad_alloc&) {
    why = std::string("out of memory while ") + doing;
  }
  return false;
}

bool decode(const std::uint8_t* data, std::size_t size, int imread_mode, cv::Mat& out,
            std::string& why) {
  const bool ok = guarded("decoding", why, [&] {
    const cv::Mat bytes(1, static_cast<int>(size), CV_8UC1, const_cast<std::uint8_t*>(data));
    out = cv::imdecode(bytes, imread_mode);
    if (out.empty()) why = "OpenCV cannot decode it";
    return !out.empty();
  });
  if (!ok) out.release();
  return ok;
}

bool encode(const char* ext, const cv::Mat& image, const std::vector<int>& params,
            std::vector<std::uint8_t>& out, std::string& why) {
  const bool ok = guarded("encoding", why, [&] {
    if (cv::imencode(ext, image, out, params)) return true;
    why = std::string("OpenCV cannot encode it as ") + ext;
    return false;
  });
  if (!ok) out.clear();
  return ok;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) const labelpose::drivers::CodecTable*
labelpose_codec_table() {
  static const labelpose::drivers::CodecTable table{labelpose::drivers::kCodecModuleAbi, decode,
                                                    encode};
  return &table;
}
