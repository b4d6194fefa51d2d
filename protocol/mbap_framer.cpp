// SPDX-License-Identifier: Apache-2.0
// MbapFramer.
#include "protocol/mbap_framer.hpp"

namespace labelpose::protocol {

void MbapFramer::feed(std::span<const std::uint8_t> bytes) {
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

MbapFramer::Next MbapFramer::next() {
  // The header fields are checked as soon as they are there, so garbage closes the connection
  // at once instead of waiting for a length that will never arrive.
  if (buffer_.size() >= 4 && (buffer_[2] != 0 || buffer_[3] != 0)) return Next::kMalformed;
  if (buffer_.size() < 6) return Next::kNeedMore;
  const std::size_t length = (std::size_t{buffer_[4]} << 8) | buffer_[5];
  if (length < 2 || length > kMaxAduBytes - 6) return Next::kMalformed;
  const std::size_t total = 6 + length;
  if (buffer_.size() < total) return Next::kNeedMore;
  frame_.assign(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(total));
  buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(total));
  return Next::kFrame;
}

}  // namespace labelpose::protocol
