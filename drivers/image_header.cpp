// SPDX-License-Identifier: Apache-2.0
// Header fields of PNG, JPEG, TIFF, BMP and PNM, as the specifications place them and as
// OpenCV's decoders (and the libraries under them) read them.
#include "drivers/image_header.hpp"

#include <array>
#include <cctype>
#include <cstring>

namespace labelpose::drivers {

namespace {

using Bytes = std::span<const std::uint8_t>;

std::uint32_t be16(Bytes b, std::size_t at) {
  return static_cast<std::uint32_t>(b[at]) << 8 | b[at + 1];
}
std::uint32_t be32(Bytes b, std::size_t at) { return be16(b, at) << 16 | be16(b, at + 2); }
std::uint32_t le16(Bytes b, std::size_t at) {
  return static_cast<std::uint32_t>(b[at + 1]) << 8 | b[at];
}
std::uint32_t le32(Bytes b, std::size_t at) { return le16(b, at + 2) << 16 | le16(b, at); }

bool starts_with(Bytes b, std::initializer_list<std::uint8_t> sig) {
  return b.size() >= sig.size() && std::memcmp(b.data(), sig.begin(), sig.size()) == 0;
}

std::string cut_short(const char* format) {
  return std::string("its ") + format + " header is cut short";
}

// PNG: the signature, then the IHDR chunk (which the specification puts first) with width and
// height as big-endian 32-bit words.
std::variant<ImageHeader, std::string> png(Bytes b) {
  if (b.size() < 24) return cut_short("PNG");
  if (std::memcmp(b.data() + 12, "IHDR", 4) != 0) return "its PNG header has no IHDR chunk first";
  return ImageHeader{"PNG", be32(b, 16), be32(b, 20)};
}

// JPEG: the segments after SOI, up to the first frame header (SOFn; libjpeg refuses a second),
// which holds precision (1 byte), height and width (2 bytes each).
std::variant<ImageHeader, std::string> jpeg(Bytes b) {
  std::size_t at = 2;
  while (true) {
    if (at >= b.size()) return "its JPEG data ends before a frame header";
    if (b[at] != 0xFF) return "its JPEG data has no marker where a segment should start";
    while (at < b.size() && b[at] == 0xFF) ++at;  // the marker's 0xFF and any fill bytes
    if (at >= b.size()) return "its JPEG data ends before a frame header";
    const std::uint8_t marker = b[at];
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD8)) {  // segments without a length
      ++at;
      continue;
    }
    if (marker == 0xD9 || marker == 0xDA)
      return "its JPEG data has no frame header before the scan";
    if (at + 3 > b.size()) return cut_short("JPEG");
    const std::uint32_t length = be16(b, at + 1);
    const bool frame = marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 &&
                       marker != 0xCC;  // C4 DHT, C8 reserved, CC DAC
    if (frame) {
      if (length < 8 || at + 8 > b.size()) return cut_short("JPEG");
      return ImageHeader{"JPEG", be16(b, at + 6), be16(b, at + 4)};
    }
    if (length < 2) return "its JPEG data has a segment shorter than its own length field";
    at += 1 + length;
  }
}

// TIFF: the first image file directory (what imread decodes), tags ImageWidth (256) and
// ImageLength (257), each a SHORT or a LONG; the first of duplicated tags counts, as in libtiff.
std::variant<ImageHeader, std::string> tiff(Bytes b) {
  const bool le = b[0] == 'I';
  auto u16 = [&](std::size_t at) { return le ? le16(b, at) : be16(b, at); };
  auto u32 = [&](std::size_t at) { return le ? le32(b, at) : be32(b, at); };
  if (b.size() < 8) return cut_short("TIFF");
  const std::uint64_t ifd = u32(4);
  if (ifd + 2 > b.size()) return cut_short("TIFF");
  const std::uint64_t count = u16(ifd);
  std::array<std::uint64_t, 2> size{};  // width, height; 0 = not seen
  std::array<bool, 2> seen{};
  for (std::uint64_t i = 0; i < count; ++i) {
    const std::uint64_t entry = ifd + 2 + 12 * i;
    if (entry + 12 > b.size()) return cut_short("TIFF");
    const std::uint32_t tag = u16(entry);
    if (tag != 256 && tag != 257) continue;
    const std::size_t k = tag - 256;
    if (seen[k]) continue;
    const std::uint32_t type = u16(entry + 2);
    if (type == 3) {
      size[k] = u16(entry + 8);
    } else if (type == 4) {
      size[k] = u32(entry + 8);
    } else {
      return "its TIFF header gives the image size as type " + std::to_string(type) +
             ", not SHORT or LONG";
    }
    seen[k] = true;
  }
  if (!seen[0] || !seen[1]) return "its TIFF header has no ImageWidth or no ImageLength";
  return ImageHeader{"TIFF", size[0], size[1]};
}

// BMP: the file header (14 bytes), then an info header whose size says its kind: 12 bytes
// (OS/2, 16-bit sizes) or at least 36 (Windows, signed 32-bit; a negative height is top-down),
// which is how OpenCV's decoder reads it; it refuses the sizes in between.
std::variant<ImageHeader, std::string> bmp(Bytes b) {
  if (b.size() < 18) return cut_short("BMP");
  const std::uint32_t info = le32(b, 14);
  if (info == 12) {
    if (b.size() < 22) return cut_short("BMP");
    return ImageHeader{"BMP", le16(b, 18), le16(b, 20)};
  }
  if (info < 36) return "its BMP info header has an unknown size of " + std::to_string(info);
  if (b.size() < 26) return cut_short("BMP");
  const auto width = static_cast<std::int32_t>(le32(b, 18));
  const auto height = static_cast<std::int32_t>(le32(b, 22));
  auto magnitude = [](std::int32_t v) {
    return static_cast<std::uint64_t>(v < 0 ? -static_cast<std::int64_t>(v) : v);
  };
  return ImageHeader{"BMP", magnitude(width), magnitude(height)};
}

// PNM: "P1".."P6", then width and height as decimal numbers between whitespace and '#' comments.
std::variant<ImageHeader, std::string> pnm(Bytes b) {
  std::size_t at = 2;
  std::array<std::uint64_t, 2> size{};
  for (auto& v : size) {
    while (at < b.size() && (std::isspace(b[at]) || b[at] == '#')) {
      if (b[at] == '#') {
        while (at < b.size() && b[at] != '\n' && b[at] != '\r') ++at;
      } else {
        ++at;
      }
    }
    if (at >= b.size()) return cut_short("PNM");
    if (!std::isdigit(b[at])) return "its PNM header has no width and height";
    // Saturates instead of overflowing: any size this large is refused by the caller anyway.
    for (; at < b.size() && std::isdigit(b[at]); ++at) {
      v = v > (std::uint64_t{1} << 40) ? v : v * 10 + (b[at] - '0');
    }
  }
  return ImageHeader{"PNM", size[0], size[1]};
}

}  // namespace

std::variant<ImageHeader, std::string> read_image_header(std::span<const std::uint8_t> bytes) {
  if (starts_with(bytes, {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'})) return png(bytes);
  if (starts_with(bytes, {0xFF, 0xD8, 0xFF})) return jpeg(bytes);
  if (starts_with(bytes, {'I', 'I', 0x2A, 0x00}) || starts_with(bytes, {'M', 'M', 0x00, 0x2A})) {
    return tiff(bytes);
  }
  if (starts_with(bytes, {'B', 'M'})) return bmp(bytes);
  if (bytes.size() >= 3 && bytes[0] == 'P' && bytes[1] >= '1' && bytes[1] <= '6' &&
      std::isspace(bytes[2])) {
    return pnm(bytes);
  }
  return std::string("it is not PNG, JPEG, TIFF, BMP or PNM, the image formats read here");
}

}  // namespace labelpose::drivers
