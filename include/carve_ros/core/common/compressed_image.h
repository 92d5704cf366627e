#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

// Decoding of sensor_msgs/CompressedImage payloads (JPEG / PNG colour, compressedDepth) without
// ROS types, with the same checks as raw images (image_layout.h, image_limits.h): the size is read
// from the file's own header and checked against the image limits BEFORE anything is decoded or
// allocated, and the payload's structure is walked so that truncated data is refused instead of
// decoded into a partial picture. Every failure is a carve::Error naming what was expected and
// what came.
namespace carve {

enum class CompressedCodec { kJpeg, kPng };
std::string compressedCodecName(CompressedCodec codec);  // "jpeg" | "png"

// sensor_msgs/CompressedImage::format, as the image_transport plugins write it:
//   compressed:       "<encoding>; <jpeg|png> compressed <target>", e.g.
//                     "rgb8; jpeg compressed bgr8", "mono8; jpeg compressed " (target empty:
//                     the pixels as the encoding); old bags just "jpeg" / "png";
//   compressedDepth:  "<16UC1|32FC1>; compressedDepth [png]" (a 12-byte header, then a PNG);
//                     "compressedDepth rvl" is refused as not supported.
struct CompressedFormat {
  std::string encoding;  // the raw image's encoding before compression; empty for "jpeg"/"png"
  CompressedCodec codec = CompressedCodec::kJpeg;
  bool depth = false;  // compressedDepth
  // What the pixels were converted to before compressing ("bgr8", "rgb8", "mono8", "bgr16"),
  // empty when not said. "rgb*" means an RGB buffer was handed to the encoder as it is, so the
  // decoder's BGR channels hold R, G, B.
  std::string target;
};
// Throws carve::Error naming the format and what is accepted (tiff, bayer targets, rvl, unknown).
CompressedFormat parseCompressedFormat(const std::string& format);

// What a JPEG or PNG says about itself, read without decoding.
struct CompressedHeader {
  CompressedCodec codec = CompressedCodec::kJpeg;
  int width = 0;
  int height = 0;
  int channels = 0;   // components in the file: JPEG 1/3/4; PNG grey 1, grey+alpha 2, RGB and
                      // palette 3, RGBA 4
  int bit_depth = 0;  // bits per sample: JPEG 8; PNG 1, 2, 4, 8 or 16
};

// Reads the header of a JPEG (the SOFn frame header, found by walking the marker segments from
// SOI) or a PNG (IHDR), recognised by its signature, and walks the rest of the structure: a JPEG
// must have a scan (SOS) and an EOI marker after it, a PNG chunks that fit the data up to IEND
// with an IDAT before it. Checks width x height against kMaxImagePixels / kMaxImageAspectRatio
// (image_limits.h), so a 100000 x 100000 header is refused before any decoding. Supported JPEG
// processes: baseline, extended and progressive (SOF0/1/2, and SOF9/10 arithmetic), 8-bit.
// Throws carve::Error, e.g. "JPEG: truncated (no EOI marker after the scan data, 5120 bytes)".
CompressedHeader peekCompressedHeader(const std::uint8_t* data, std::size_t size);

// A colour CompressedImage payload -> CV_8UC3 RGB (an owned image). Mono -> grey replicated;
// alpha dropped; 16-bit PNG -> 8 bit (divided by 256, as toRgb does for mono16). The payload's
// signature must match the format's codec and the decoded size must equal the header's.
// A compressedDepth format is refused (use decodeCompressedDepth).
// Limitation: a JPEG whose entropy-coded data is damaged but whose markers are intact decodes
// (libjpeg only warns) into a damaged picture of the right size.
cv::Mat decodeCompressedColour(const std::uint8_t* data, std::size_t size,
                               const std::string& format);

// A depth CompressedImage payload -> CV_32FC1 metres, NaN invalid (REP 118):
//   "16UC1; compressedDepth [png]": a 12-byte header {int32 format; float depthQuantA,
//     depthQuantB} (host byte order, as compressed_depth_image_transport writes it), then a
//     16-bit PNG in millimetres; 0 invalid.
//   "32FC1; compressedDepth [png]": the same header (format 0 = inverse depth), then a 16-bit PNG
//     of quantised inverse depth v: depth = depthQuantA / (v - depthQuantB); v = 0, and a depth
//     that is not finite and > 0, invalid.
//   "16UC1; png compressed ..." / "mono16; png compressed ..." (the compressed plugin on a depth
//     image): a 16-bit grey PNG in millimetres.
// Throws carve::Error for JPEG (lossy depth), rvl, non-depth encodings, bad headers or PNGs.
cv::Mat decodeCompressedDepth(const std::uint8_t* data, std::size_t size,
                              const std::string& format);

}  // namespace carve
