// libFuzzer harness: sensor_msgs/CompressedImage payloads into the ROS-free decoder
// (core/common/compressed_image.h) the compressed colour and depth callbacks run. Input: one
// selector byte, then the payload. A selector below the size of kFormats picks a format string
// as image_transport writes it; any other value takes the format from the payload up to its
// first '\n' (so the parser is fuzzed too) and decodes the rest. carve::Error is the only
// acceptable rejection; an accepted header must be within the image limits, and a decoded image
// must have the header's size and the documented type.
//
// Decoding is skipped when the header claims more than 1 Mpx (the peek still runs): the limits
// allow 64 Mpx, and decoding that many pixels of noise takes seconds, which would make the
// fuzzer find slow inputs instead of bugs. The unit tests cover the large-size paths.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>

#include "carve_ros/core/common/compressed_image.h"
#include "carve_ros/core/common/image_limits.h"
#include "fuzz_support.h"

namespace {
constexpr const char* kTarget = "compressed_image";
constexpr std::uint64_t kMaxDecodedPixels = std::uint64_t{1} << 20;
constexpr std::size_t kDepthHeaderBytes = 12;

const char* const kFormats[] = {
    "rgb8; jpeg compressed bgr8",
    "bgr8; png compressed bgr8",
    "mono8; jpeg compressed ",
    "mono8; png compressed ",
    "jpeg",
    "png",
    "rgb8; png compressed rgb8",
    "rgb16; png compressed bgr16",
    "16UC1; compressedDepth png",
    "32FC1; compressedDepth png",
    "16UC1; png compressed ",
    "32FC1; compressedDepth",
};
constexpr std::size_t kFormatCount = sizeof(kFormats) / sizeof(kFormats[0]);

// The header of `payload` when it is within the decode budget; nullopt-like false otherwise.
bool smallEnough(const std::uint8_t* payload, std::size_t size, carve::CompressedHeader* header) {
  try {
    *header = carve::peekCompressedHeader(payload, size);
  } catch (const carve::Error&) {
    return true;  // the decoder will refuse it the same way, cheaply
  }
  const std::uint64_t w = static_cast<std::uint64_t>(header->width);
  const std::uint64_t h = static_cast<std::uint64_t>(header->height);
  if (!carve::imageSizeProblem(w, h).empty()) {
    carve::fuzz::violated(
        kTarget, "peekCompressedHeader accepted " + std::to_string(w) + "x" + std::to_string(h));
  }
  return w * h <= kMaxDecodedPixels;
}

void checkDecoded(const cv::Mat& out, int type, const carve::CompressedHeader& header,
                  const std::string& what) {
  if (out.type() != type || out.cols != header.width || out.rows != header.height) {
    carve::fuzz::violated(kTarget, what + " returned " + std::to_string(out.cols) + "x" +
                                       std::to_string(out.rows) + " type " +
                                       std::to_string(out.type()) + " for a " +
                                       std::to_string(header.width) + "x" +
                                       std::to_string(header.height) + " header");
  }
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  carve::fuzz::silenceCoreLog();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return -1;
  std::string format;
  const std::uint8_t* payload = data + 1;
  std::size_t payload_size = size - 1;
  if (data[0] < kFormatCount) {
    format = kFormats[data[0]];
  } else {
    const auto* newline =
        static_cast<const std::uint8_t*>(std::memchr(payload, '\n', payload_size));
    if (newline == nullptr) return -1;
    format.assign(reinterpret_cast<const char*>(payload), newline - payload);
    payload_size -= static_cast<std::size_t>(newline + 1 - payload);
    payload = newline + 1;
  }
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] { carve::parseCompressedFormat(format); });

  // Colour: the whole payload is the image.
  carve::CompressedHeader header;
  if (smallEnough(payload, payload_size, &header)) {
    carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
      checkDecoded(carve::decodeCompressedColour(payload, payload_size, format), CV_8UC3, header,
                   "decodeCompressedColour");
    });
  }
  // Depth: compressedDepth puts a 12-byte header first; a png compressed depth image does not.
  bool compressed_depth = false;
  try {
    compressed_depth = carve::parseCompressedFormat(format).depth;
  } catch (const carve::Error&) {
  }
  const std::size_t skip = compressed_depth ? std::min(payload_size, kDepthHeaderBytes) : 0;
  carve::CompressedHeader depth_header;
  if (smallEnough(payload + skip, payload_size - skip, &depth_header)) {
    carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
      checkDecoded(carve::decodeCompressedDepth(payload, payload_size, format), CV_32FC1,
                   depth_header, "decodeCompressedDepth");
    });
  }
  return 0;
}
