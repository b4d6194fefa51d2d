// SPDX-License-Identifier: Apache-2.0
// Encoding images, and decoding every format but PNG, through OpenCV's imgcodecs in a module
// loaded on first use (drivers/codec_module.hpp says why it is not linked). Programs of ours
// call these, never cv::imread, cv::imwrite, cv::imdecode or cv::imencode.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

namespace labelpose::drivers {

/// cv::imdecode of `bytes` with `imread_mode`, in the codec module: an empty Mat with the reason
/// in `why` when the data cannot be decoded or the module cannot be loaded.
cv::Mat decode_with_opencv(std::span<const std::uint8_t> bytes, int imread_mode, std::string& why);

/// cv::imencode of `image` to the format of `ext` (".png", ".jpg", ...) with OpenCV's `params`
/// (cv::IMWRITE_JPEG_QUALITY, 80, ...). False with the reason in `why`.
bool encode_image(const std::string& ext, const cv::Mat& image, std::vector<std::uint8_t>& out,
                  std::string& why, const std::vector<int>& params = {});

/// `image` written to `path` in the format its extension names, as cv::imwrite would. False with
/// the reason in `why`; a file cut short (a full disk) is removed.
bool write_image_file(const std::string& path, const cv::Mat& image, std::string& why,
                      const std::vector<int>& params = {});

}  // namespace labelpose::drivers
