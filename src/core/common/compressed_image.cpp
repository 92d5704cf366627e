#include "carve_ros/core/common/compressed_image.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <sstream>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/image_limits.h"

namespace carve {
namespace {

// compressed_depth_image_transport's ConfigHeader: {int32 format; float depthParam[2]}.
constexpr std::size_t kDepthHeaderBytes = 12;
constexpr std::int32_t kInverseDepthFormat = 0;  // its INV_DEPTH
constexpr std::array<std::uint8_t, 8> kPngSignature = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return {};
  const auto last = s.find_last_not_of(" \t\r\n");
  return s.substr(first, last - first + 1);
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::vector<std::string> words(const std::string& s) {
  std::istringstream in(s);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

std::string hexByte(std::uint8_t b) {
  char buf[8];
  std::snprintf(buf, sizeof(buf), "0x%02X", b);
  return buf;
}

std::string quoted(const std::string& s) { return "'" + s + "'"; }

std::uint32_t be16(const std::uint8_t* p) { return (std::uint32_t{p[0]} << 8) | p[1]; }
std::uint32_t be32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         p[3];
}

CompressedCodec codecFromWord(const std::string& word, const std::string& format) {
  const std::string w = lower(word);
  if (w == "jpeg" || w == "jpg") return CompressedCodec::kJpeg;
  if (w == "png") return CompressedCodec::kPng;
  throw Error("compressed image format " + quoted(format) + ": codec " + quoted(word) +
              " is not supported, expected jpeg or png");
}

const std::vector<std::string>& supportedTargets() {
  static const std::vector<std::string> kTargets = {"bgr8",  "rgb8",  "bgra8",  "rgba8",  "mono8",
                                                    "bgr16", "rgb16", "bgra16", "rgba16", "mono16",
                                                    "8UC1",  "8UC3",  "16UC1"};
  return kTargets;
}

std::string joined(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

CompressedFormat parseDepthTail(const std::string& tail, const std::string& format) {
  CompressedFormat f;
  f.depth = true;
  f.codec = CompressedCodec::kPng;
  const std::string codec = lower(trim(tail));
  if (codec.empty() || codec == "png") return f;  // old plugins wrote no codec: png
  if (codec == "rvl") {
    throw Error("compressed image format " + quoted(format) +
                ": compressedDepth rvl is not supported, only compressedDepth png");
  }
  throw Error("compressed image format " + quoted(format) + ": compressedDepth codec " +
              quoted(codec) + " is not supported, expected png");
}

[[noreturn]] void jpegTruncated(std::size_t size, const std::string& where) {
  throw Error("JPEG (" + std::to_string(size) + " bytes): truncated " + where);
}

bool isSofMarker(std::uint8_t m) {
  return m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
}

CompressedHeader peekJpeg(const std::uint8_t* data, std::size_t size) {
  CompressedHeader h;
  h.codec = CompressedCodec::kJpeg;
  bool have_frame = false;
  std::size_t p = 2;  // after SOI
  std::size_t scan_start = 0;
  while (true) {
    if (p >= size) jpegTruncated(size, "before its first scan (no SOS marker)");
    if (data[p] != 0xFF) {
      throw Error("JPEG (" + std::to_string(size) + " bytes): expected a marker (0xFF) at offset " +
                  std::to_string(p) + ", got " + hexByte(data[p]));
    }
    while (p < size && data[p] == 0xFF) ++p;  // fill bytes
    if (p >= size) jpegTruncated(size, "inside a marker");
    const std::uint8_t m = data[p++];
    if (m == 0x01 || (m >= 0xD0 && m <= 0xD7)) continue;  // TEM, RSTn: no segment
    if (m == 0x00 || m == 0xD8 || m == 0xD9) {
      throw Error("JPEG (" + std::to_string(size) + " bytes): unexpected marker 0xFF" +
                  hexByte(m).substr(2) + " at offset " + std::to_string(p - 2) +
                  " before the first scan");
    }
    if (p + 2 > size)
      jpegTruncated(size, "inside the length of segment 0xFF" + hexByte(m).substr(2));
    const std::size_t length = be16(data + p);
    if (length < 2) {
      throw Error("JPEG (" + std::to_string(size) + " bytes): segment 0xFF" + hexByte(m).substr(2) +
                  " at offset " + std::to_string(p - 2) + " has length " + std::to_string(length) +
                  ", expected >= 2");
    }
    if (p + length > size) {
      jpegTruncated(size, "inside segment 0xFF" + hexByte(m).substr(2) + " (" +
                              std::to_string(length) + " bytes at offset " + std::to_string(p - 2) +
                              ")");
    }
    const std::uint8_t* seg = data + p;
    if (isSofMarker(m)) {
      if (m != 0xC0 && m != 0xC1 && m != 0xC2 && m != 0xC9 && m != 0xCA) {
        throw Error("JPEG: frame type SOF" + std::to_string(m - 0xC0) +
                    " (lossless or hierarchical) is not supported, expected baseline, extended "
                    "or progressive (SOF0/1/2/9/10)");
      }
      if (have_frame) throw Error("JPEG: a second frame header (SOF) before the first scan");
      if (length < 8) {
        throw Error("JPEG: frame header of " + std::to_string(length) + " bytes, expected >= 8");
      }
      const int precision = seg[2];
      h.height = static_cast<int>(be16(seg + 3));
      h.width = static_cast<int>(be16(seg + 5));
      h.channels = seg[7];
      h.bit_depth = precision;
      if (precision != 8) {
        throw Error("JPEG: " + std::to_string(precision) +
                    "-bit samples are not supported, expected 8");
      }
      if (h.channels != 1 && h.channels != 3 && h.channels != 4) {
        throw Error("JPEG: " + std::to_string(h.channels) + " components, expected 1, 3 or 4");
      }
      if (length != 8 + 3 * static_cast<std::size_t>(h.channels)) {
        throw Error("JPEG: frame header of " + std::to_string(length) + " bytes for " +
                    std::to_string(h.channels) + " components, expected " +
                    std::to_string(8 + 3 * h.channels));
      }
      if (h.height == 0) {
        throw Error("JPEG: height 0 (defined later by a DNL marker) is not supported");
      }
      checkImageSize(static_cast<std::uint64_t>(h.width), static_cast<std::uint64_t>(h.height),
                     "JPEG");
      have_frame = true;
    } else if (m == 0xDA) {
      if (!have_frame) throw Error("JPEG: a scan (SOS) before any frame header (SOF)");
      scan_start = p + length;
      break;
    }
    p += length;
  }
  // Entropy-coded data stuffs every 0xFF with 0x00, so FF D9 after the first scan header is the
  // EOI (padding after it is tolerated). libjpeg fills a cut-off scan with grey and only warns.
  for (std::size_t i = size - 1; i > scan_start; --i) {
    if (data[i - 1] == 0xFF && data[i] == 0xD9) return h;
  }
  jpegTruncated(size, "(no EOI marker after the scan data)");
}

[[noreturn]] void pngTruncated(std::size_t size, const std::string& where) {
  throw Error("PNG (" + std::to_string(size) + " bytes): truncated " + where);
}

CompressedHeader peekPng(const std::uint8_t* data, std::size_t size) {
  CompressedHeader h;
  h.codec = CompressedCodec::kPng;
  std::uint64_t p = kPngSignature.size();
  if (p + 8 + 13 + 4 > size) pngTruncated(size, "inside its IHDR chunk");
  if (be32(data + p) != 13 || std::memcmp(data + p + 4, "IHDR", 4) != 0) {
    throw Error("PNG: expected an IHDR chunk of 13 bytes first, got '" +
                std::string(reinterpret_cast<const char*>(data + p + 4), 4) + "' of " +
                std::to_string(be32(data + p)) + " bytes");
  }
  const std::uint8_t* ihdr = data + p + 8;
  const std::uint64_t width = be32(ihdr);
  const std::uint64_t height = be32(ihdr + 4);
  const int bit_depth = ihdr[8];
  const int colour_type = ihdr[9];
  std::vector<int> depths;
  switch (colour_type) {
    case 0:
      h.channels = 1, depths = {1, 2, 4, 8, 16};
      break;
    case 2:
      h.channels = 3, depths = {8, 16};
      break;
    case 3:
      h.channels = 3, depths = {1, 2, 4, 8};
      break;
    case 4:
      h.channels = 2, depths = {8, 16};
      break;
    case 6:
      h.channels = 4, depths = {8, 16};
      break;
    default:
      throw Error("PNG: colour type " + std::to_string(colour_type) +
                  ", expected 0 (grey), 2 (RGB), 3 (palette), 4 (grey+alpha) or 6 (RGBA)");
  }
  if (std::find(depths.begin(), depths.end(), bit_depth) == depths.end()) {
    throw Error("PNG: bit depth " + std::to_string(bit_depth) + " is invalid for colour type " +
                std::to_string(colour_type));
  }
  if (ihdr[10] != 0 || ihdr[11] != 0 || ihdr[12] > 1) {
    throw Error("PNG: compression/filter/interlace methods " + std::to_string(ihdr[10]) + "/" +
                std::to_string(ihdr[11]) + "/" + std::to_string(ihdr[12]) +
                ", expected 0/0/0 or 0/0/1");
  }
  checkImageSize(width, height, "PNG");
  h.width = static_cast<int>(width);
  h.height = static_cast<int>(height);
  h.bit_depth = bit_depth;
  // The chunks must fit the data up to IEND: libpng reports a cut-off IDAT only as an error in
  // the middle of decoding, and nothing at all when IEND alone is missing.
  bool have_idat = false;
  while (true) {
    if (p + 12 > size) pngTruncated(size, "(no IEND chunk)");
    const std::uint64_t length = be32(data + p);
    const std::string type(reinterpret_cast<const char*>(data + p + 4), 4);
    if (length > 0x7FFFFFFFu) {
      throw Error("PNG: chunk length " + std::to_string(length) + " at offset " +
                  std::to_string(p) + ", expected < 2^31");
    }
    if (p + 12 + length > size) {
      pngTruncated(size, "inside chunk " + quoted(type) + " (" + std::to_string(length) +
                             " bytes at offset " + std::to_string(p) + ")");
    }
    if (type == "IDAT") have_idat = true;
    if (type == "IEND") break;
    p += 12 + length;
  }
  if (!have_idat) throw Error("PNG: no image data (IDAT chunk) before IEND");
  return h;
}

std::string describe(const CompressedHeader& h) {
  return std::to_string(h.width) + "x" + std::to_string(h.height) + " " +
         compressedCodecName(h.codec) + " (" + std::to_string(h.channels) + " channels, " +
         std::to_string(h.bit_depth) + "-bit)";
}

// cv::imdecode of a payload whose header was checked: an empty result, an OpenCV exception or a
// size other than the header's is a carve::Error.
cv::Mat decodeChecked(const std::uint8_t* data, std::size_t size, const CompressedHeader& h) {
  if (size > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    throw Error("compressed image of " + std::to_string(size) + " bytes, expected < 2 GB");
  }
  const cv::Mat buffer(1, static_cast<int>(size), CV_8UC1, const_cast<std::uint8_t*>(data));
  cv::Mat decoded;
  try {
    // UNCHANGED: 16-bit PNGs stay 16-bit, and no EXIF rotation changes the header's size.
    decoded = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw Error("decoding " + describe(h) + " failed: " + e.what());
  }
  if (decoded.empty()) throw Error("decoding " + describe(h) + " failed (corrupt data)");
  if (decoded.cols != h.width || decoded.rows != h.height) {
    throw Error("decoding " + describe(h) + " gave a " + std::to_string(decoded.cols) + "x" +
                std::to_string(decoded.rows) + " image, expected the header's size");
  }
  return decoded;
}

bool isRgbTarget(const std::string& target) { return target.rfind("rgb", 0) == 0; }

cv::Mat toDepthFromMillimetres(const cv::Mat& mm) {
  cv::Mat depth;
  mm.convertTo(depth, CV_32F, 1e-3);
  depth.setTo(std::numeric_limits<float>::quiet_NaN(), mm == 0);
  return depth;
}

cv::Mat decode16BitGreyPng(const std::uint8_t* data, std::size_t size, const std::string& what) {
  const CompressedHeader h = peekCompressedHeader(data, size);
  if (h.codec != CompressedCodec::kPng || h.channels != 1 || h.bit_depth != 16) {
    throw Error(what + ": expected a 16-bit grey PNG, got a " + describe(h));
  }
  cv::Mat decoded = decodeChecked(data, size, h);
  if (decoded.type() != CV_16UC1) {
    throw Error(what + ": decoding gave type " + cv::typeToString(decoded.type()) +
                ", expected CV_16UC1");
  }
  return decoded;
}

}  // namespace

std::string compressedCodecName(CompressedCodec codec) {
  return codec == CompressedCodec::kJpeg ? "jpeg" : "png";
}

CompressedFormat parseCompressedFormat(const std::string& format) {
  const std::string text = trim(format);
  if (text.empty()) {
    throw Error("compressed image format is empty, expected e.g. 'bgr8; jpeg compressed bgr8'");
  }
  const auto semicolon = text.find(';');
  if (semicolon == std::string::npos) {  // old plugins: "jpeg", "png", "compressedDepth"
    if (text.rfind("compressedDepth", 0) == 0) {
      return parseDepthTail(text.substr(std::string("compressedDepth").size()), format);
    }
    CompressedFormat f;
    f.codec = codecFromWord(text, format);
    return f;
  }
  const std::string encoding = trim(text.substr(0, semicolon));
  const std::string rest = trim(text.substr(semicolon + 1));
  if (rest.rfind("compressedDepth", 0) == 0) {
    CompressedFormat f = parseDepthTail(rest.substr(std::string("compressedDepth").size()), format);
    f.encoding = encoding;
    return f;
  }
  const std::vector<std::string> w = words(rest);
  if (w.size() < 2 || w.size() > 3 || w[1] != "compressed") {
    throw Error("compressed image format " + quoted(format) +
                ": expected '<encoding>; <jpeg|png> compressed [<target>]' or "
                "'<encoding>; compressedDepth [png]'");
  }
  CompressedFormat f;
  f.encoding = encoding;
  f.codec = codecFromWord(w[0], format);
  if (w.size() == 3) {
    const auto& targets = supportedTargets();
    if (std::find(targets.begin(), targets.end(), w[2]) == targets.end()) {
      throw Error("compressed image format " + quoted(format) + ": target encoding " +
                  quoted(w[2]) + " is not supported, expected one of: " + joined(targets));
    }
    f.target = w[2];
  }
  return f;
}

CompressedHeader peekCompressedHeader(const std::uint8_t* data, std::size_t size) {
  if (data == nullptr && size > 0) throw Error("compressed image: null data");
  if (size < kPngSignature.size()) {
    throw Error("compressed image of " + std::to_string(size) +
                " bytes, too short for a JPEG or PNG");
  }
  if (data[0] == 0xFF && data[1] == 0xD8) return peekJpeg(data, size);
  if (std::equal(kPngSignature.begin(), kPngSignature.end(), data)) return peekPng(data, size);
  throw Error("compressed image: expected a JPEG (FF D8) or PNG (89 50 4E 47 ...) signature, got " +
              hexByte(data[0]) + " " + hexByte(data[1]) + " " + hexByte(data[2]) + " " +
              hexByte(data[3]));
}

namespace {

cv::Mat decodeColour(const std::uint8_t* data, std::size_t size, const std::string& format) {
  const CompressedFormat f = parseCompressedFormat(format);
  if (f.depth) {
    throw Error("compressed image format " + quoted(format) +
                " is a depth format, expected a colour one (jpeg or png compressed)");
  }
  const CompressedHeader h = peekCompressedHeader(data, size);
  if (h.codec != f.codec) {
    throw Error("compressed image format " + quoted(format) + " says " +
                compressedCodecName(f.codec) + ", but the data is a " + describe(h));
  }
  cv::Mat decoded = decodeChecked(data, size, h);
  if (decoded.depth() == CV_16U) {
    cv::Mat eight;
    decoded.convertTo(eight, CV_8U, 1.0 / 256.0);
    decoded = eight;
  }
  if (decoded.depth() != CV_8U) {
    throw Error("decoding " + describe(h) + " gave type " + cv::typeToString(decoded.type()) +
                ", expected 8- or 16-bit samples");
  }
  // OpenCV hands colour out as B, G, R(, A); an "rgb*" target put R, G, B in those slots.
  const bool swap = !isRgbTarget(f.target);
  cv::Mat rgb;
  switch (decoded.channels()) {
    case 1:
      cv::cvtColor(decoded, rgb, cv::COLOR_GRAY2RGB);
      break;
    case 3:
      if (swap) {
        cv::cvtColor(decoded, rgb, cv::COLOR_BGR2RGB);
      } else {
        rgb = decoded;
      }
      break;
    case 4:
      cv::cvtColor(decoded, rgb, swap ? cv::COLOR_BGRA2RGB : cv::COLOR_BGRA2BGR);
      break;
    default:
      throw Error("decoding " + describe(h) + " gave " + std::to_string(decoded.channels()) +
                  " channels, expected 1, 3 or 4");
  }
  return rgb;
}

cv::Mat decodeDepth(const std::uint8_t* data, std::size_t size, const std::string& format) {
  const CompressedFormat f = parseCompressedFormat(format);
  const std::string what = "compressed depth " + quoted(format);
  if (!f.depth) {
    if (f.codec != CompressedCodec::kPng) {
      throw Error(what +
                  ": JPEG is lossy and refused for metric depth, expected "
                  "'16UC1; compressedDepth png' or '16UC1; png compressed'");
    }
    if (f.encoding != "16UC1" && f.encoding != "mono16") {
      throw Error(what + ": encoding " + quoted(f.encoding) +
                  ", expected 16UC1 or mono16 (millimetres) for a png compressed depth image");
    }
    return toDepthFromMillimetres(decode16BitGreyPng(data, size, what));
  }
  if (f.encoding != "16UC1" && f.encoding != "mono16" && f.encoding != "32FC1") {
    throw Error(what + ": encoding " + quoted(f.encoding) +
                ", expected 16UC1, mono16 or 32FC1 before '; compressedDepth'");
  }
  if (data == nullptr || size <= kDepthHeaderBytes) {
    throw Error(what + ": " + std::to_string(size) + " bytes, expected a " +
                std::to_string(kDepthHeaderBytes) + "-byte header followed by a PNG");
  }
  std::int32_t header_format = 0;
  float quant_a = 0.0f;
  float quant_b = 0.0f;
  std::memcpy(&header_format, data, 4);
  std::memcpy(&quant_a, data + 4, 4);
  std::memcpy(&quant_b, data + 8, 4);
  const cv::Mat raw = decode16BitGreyPng(data + kDepthHeaderBytes, size - kDepthHeaderBytes, what);
  if (f.encoding != "32FC1") return toDepthFromMillimetres(raw);

  if (header_format != kInverseDepthFormat) {
    throw Error(what + ": header format " + std::to_string(header_format) + ", expected " +
                std::to_string(kInverseDepthFormat) + " (inverse depth)");
  }
  if (!std::isfinite(quant_a) || !std::isfinite(quant_b) || quant_a == 0.0f) {
    throw Error(what + ": quantisation parameters A=" + std::to_string(quant_a) +
                ", B=" + std::to_string(quant_b) + ", expected finite numbers with A != 0");
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat depth(raw.size(), CV_32FC1);
  for (int v = 0; v < raw.rows; ++v) {
    const std::uint16_t* in = raw.ptr<std::uint16_t>(v);
    float* out = depth.ptr<float>(v);
    for (int u = 0; u < raw.cols; ++u) {
      const float d = in[u] == 0 ? nan : quant_a / (static_cast<float>(in[u]) - quant_b);
      out[u] = std::isfinite(d) && d > 0.0f ? d : nan;
    }
  }
  return depth;
}

// OpenCV reports its own failures (an allocation, a conversion) as cv::Exception: the boundary
// promises carve::Error only.
template <typename Decode>
cv::Mat guarded(Decode&& decode, const std::string& format) {
  try {
    return decode();
  } catch (const cv::Exception& e) {
    throw Error("compressed image format '" + format + "': OpenCV failed: " + e.what());
  }
}

}  // namespace

cv::Mat decodeCompressedColour(const std::uint8_t* data, std::size_t size,
                               const std::string& format) {
  return guarded([&] { return decodeColour(data, size, format); }, format);
}

cv::Mat decodeCompressedDepth(const std::uint8_t* data, std::size_t size,
                              const std::string& format) {
  return guarded([&] { return decodeDepth(data, size, format); }, format);
}

}  // namespace carve
