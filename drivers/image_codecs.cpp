// SPDX-License-Identifier: Apache-2.0
// The codec module, loaded once per process the first time it is needed, through dlopen.
#include "drivers/image_codecs.hpp"

#include <dlfcn.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <vector>

#include "drivers/codec_module.hpp"

namespace labelpose::drivers {

namespace {

struct LoadedModule {
  const CodecTable* table = nullptr;
  std::string error;
};

// Where the module may be: beside the program's directory, as CMake laid out the build tree and
// the installed prefix (drivers/codec_module.hpp). Empty when the program's path is unknown.
std::vector<std::filesystem::path> module_paths() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  std::vector<std::filesystem::path> out;
  if (ec) return out;
  for (const char* rel :
       {LABELPOSE_CODEC_MODULE_FROM_BINDIR, LABELPOSE_CODEC_MODULE_FROM_SBINDIR}) {
    const auto p = (exe.parent_path() / rel / kCodecModuleFile).lexically_normal();
    if (std::find(out.begin(), out.end(), p) == out.end()) out.push_back(p);
  }
  return out;
}

LoadedModule load_module() {
  LoadedModule m;
  void* handle = nullptr;
  std::string tried;
  for (const auto& path : module_paths()) {
    // Never unloaded: OpenCV's codecs keep state of their own until the process ends.
    handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle != nullptr) break;
    const char* e = dlerror();
    tried += std::string(tried.empty() ? "" : "; ") + (e != nullptr ? e : path.c_str());
  }
  if (handle == nullptr) {
    m.error = "the image codec module cannot be loaded: " +
              (tried.empty() ? std::string("the program's own path is unknown") : tried);
    return m;
  }
  using Entry = const CodecTable* (*)();
  const auto entry = reinterpret_cast<Entry>(dlsym(handle, kCodecModuleSymbol));
  const CodecTable* table = entry != nullptr ? entry() : nullptr;
  if (table == nullptr || table->abi != kCodecModuleAbi || table->decode == nullptr ||
      table->encode == nullptr) {
    m.error = std::string("the image codec module ") + kCodecModuleFile +
              " is from another build of labelpose";
    return m;
  }
  m.table = table;
  return m;
}

const CodecTable* codec_module(std::string& why) {
  static const LoadedModule loaded = load_module();  // thread-safe, once
  if (loaded.table == nullptr) why = loaded.error;
  return loaded.table;
}

}  // namespace

cv::Mat decode_with_opencv(std::span<const std::uint8_t> bytes, int imread_mode, std::string& why) {
  why.clear();
  const CodecTable* codecs = codec_module(why);
  if (codecs == nullptr) return {};
  cv::Mat image;
  if (!codecs->decode(bytes.data(), bytes.size(), imread_mode, image, why)) return {};
  return image;
}

bool encode_image(const std::string& ext, const cv::Mat& image, std::vector<std::uint8_t>& out,
                  std::string& why, const std::vector<int>& params) {
  why.clear();
  out.clear();
  const CodecTable* codecs = codec_module(why);
  if (codecs == nullptr) return false;
  return codecs->encode(ext.c_str(), image, params, out, why);
}

bool write_image_file(const std::string& path, const cv::Mat& image, std::string& why,
                      const std::vector<int>& params) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext.empty()) {
    why = path + ": no extension names the image format";
    return false;
  }
  std::vector<std::uint8_t> bytes;
  if (!encode_image(ext, image, bytes, why, params)) {
    why = path + ": " + why;
    return false;
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (out) return true;
  std::error_code ec;
  std::filesystem::remove(path, ec);
  why = path + ": cannot write it";
  return false;
}

}  // namespace labelpose::drivers
