// SPDX-License-Identifier: Apache-2.0
// Fuzz target: image files as the files driver (drivers/file_source) reads them: its grab() on a
// file holding the bytes, through its header check (drivers/image_header) and OpenCV's decoders.
// The driver may refuse a file (kIo naming it) but must never crash, deliver an empty image or
// let a decoder allocate more than the image its header check allowed. OpenCV's decoders are not
// called directly: without the header check they allocate whatever a header claims (2.4 GB for a
// 44-byte Sun raster file), which is the driver's to prevent, not OpenCV's.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <variant>

#include "drivers/file_source.hpp"

namespace {

void require(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz_image: broken rule: %s\n", what);
  std::abort();
}

/// A private directory for this process's image file, removed at exit.
const std::filesystem::path& work_dir() {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() /
             ("labelpose-fuzz-image-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(work_dir(), ec);
    });
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace labelpose::drivers;
  const auto path = work_dir() / "pair.png";
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  FileSourceOptions options;
  options.left.glob = path.string();
  options.right.glob = path.string();
  options.color = size > 0 && (data[size - 1] & 1);
  FileSource source(options);
  require(source.open().empty(), "the files driver could not open its own file");
  require(source.start().empty(), "the files driver could not start");
  const GrabResult r = source.grab(std::chrono::milliseconds(100));
  if (const auto* frame = std::get_if<StereoFrame>(&r)) {
    require(!frame->left.image.empty() && !frame->right.image.empty(), "an empty image");
    require(frame->left.image.type() == (options.color ? CV_8UC3 : CV_8UC1),
            "an image of another type than configured");
  } else {
    const auto& e = std::get<GrabError>(r);
    require(e.code == GrabErrorCode::kIo, "a bad file reported as something else than kIo");
    require(e.message.find(path.string()) != std::string::npos, "an error not naming the file");
  }
  source.close();
  return 0;
}
