#include "carve_ros/core/common/compressed_image.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"

namespace carve {
namespace {

using Bytes = std::vector<std::uint8_t>;

// A smooth colour test card (JPEG-friendly), BGR as OpenCV encodes it.
cv::Mat testCardBgr(int w, int h) {
  cv::Mat bgr(h, w, CV_8UC3);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      bgr.at<cv::Vec3b>(v, u) = cv::Vec3b(static_cast<std::uint8_t>(40 + 150 * u / w),
                                          static_cast<std::uint8_t>(200 - 120 * v / h),
                                          static_cast<std::uint8_t>(60 + 60 * (u + v) / (w + h)));
    }
  }
  return bgr;
}

Bytes encode(const std::string& ext, const cv::Mat& image, const std::vector<int>& params = {}) {
  Bytes out;
  EXPECT_TRUE(cv::imencode(ext, image, out, params));
  return out;
}

double meanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  const cv::Scalar m = cv::mean(diff);
  return (m[0] + m[1] + m[2]) / 3.0;
}

// Runs `body`, which must throw carve::Error whose message contains `needle`.
template <typename Body>
void expectError(Body&& body, const std::string& needle) {
  try {
    body();
    ADD_FAILURE() << "no carve::Error (expected one containing '" << needle << "')";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

void putBe32(Bytes& b, std::size_t at, std::uint32_t v) {
  b[at] = v >> 24;
  b[at + 1] = (v >> 16) & 0xFF;
  b[at + 2] = (v >> 8) & 0xFF;
  b[at + 3] = v & 0xFF;
}

TEST(CompressedImage, ParsesTheFormatsImageTransportWrites) {
  CompressedFormat f = parseCompressedFormat("rgb8; jpeg compressed bgr8");
  EXPECT_EQ(f.encoding, "rgb8");
  EXPECT_EQ(f.codec, CompressedCodec::kJpeg);
  EXPECT_EQ(f.target, "bgr8");
  EXPECT_FALSE(f.depth);
  f = parseCompressedFormat("bgr8; png compressed bgr8");
  EXPECT_EQ(f.codec, CompressedCodec::kPng);
  f = parseCompressedFormat("mono8; jpeg compressed ");
  EXPECT_EQ(f.encoding, "mono8");
  EXPECT_EQ(f.target, "");
  f = parseCompressedFormat("jpeg");
  EXPECT_EQ(f.codec, CompressedCodec::kJpeg);
  EXPECT_EQ(f.encoding, "");
  EXPECT_EQ(parseCompressedFormat("png").codec, CompressedCodec::kPng);
  f = parseCompressedFormat("16UC1; compressedDepth png");
  EXPECT_TRUE(f.depth);
  EXPECT_EQ(f.encoding, "16UC1");
  EXPECT_EQ(f.codec, CompressedCodec::kPng);
  f = parseCompressedFormat("32FC1; compressedDepth");  // older plugins: no codec = png
  EXPECT_TRUE(f.depth);
  EXPECT_EQ(f.encoding, "32FC1");

  expectError([] { parseCompressedFormat("16UC1; compressedDepth rvl"); },
              "compressedDepth rvl is not supported");
  expectError([] { parseCompressedFormat("bgr8; tiff compressed bgr8"); },
              "codec 'tiff' is not supported, expected jpeg or png");
  expectError([] { parseCompressedFormat("bayer_rggb8; jpeg compressed bayer_rggb8"); },
              "target encoding 'bayer_rggb8' is not supported");
  expectError([] { parseCompressedFormat(""); }, "format is empty");
  expectError([] { parseCompressedFormat("rgb8; jpeg"); }, "expected '<encoding>; <jpeg|png>");
}

TEST(CompressedImage, JpegAndPngColourRoundTrip) {
  const cv::Mat bgr = testCardBgr(64, 48);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);

  const Bytes jpeg = encode(".jpg", bgr, {cv::IMWRITE_JPEG_QUALITY, 90});
  const CompressedHeader hj = peekCompressedHeader(jpeg.data(), jpeg.size());
  EXPECT_EQ(hj.codec, CompressedCodec::kJpeg);
  EXPECT_EQ(hj.width, 64);
  EXPECT_EQ(hj.height, 48);
  EXPECT_EQ(hj.channels, 3);
  const cv::Mat from_jpeg =
      decodeCompressedColour(jpeg.data(), jpeg.size(), "rgb8; jpeg compressed bgr8");
  ASSERT_EQ(from_jpeg.type(), CV_8UC3);
  ASSERT_EQ(from_jpeg.size(), rgb.size());
  EXPECT_LT(meanAbsDiff(from_jpeg, rgb), 3.0);  // JPEG q90 noise
  // The channels really are in RGB order: red is the third BGR channel.
  EXPECT_NEAR(from_jpeg.at<cv::Vec3b>(10, 50)[0], bgr.at<cv::Vec3b>(10, 50)[2], 8);

  const Bytes png = encode(".png", bgr);
  const CompressedHeader hp = peekCompressedHeader(png.data(), png.size());
  EXPECT_EQ(hp.codec, CompressedCodec::kPng);
  EXPECT_EQ(hp.channels, 3);
  EXPECT_EQ(hp.bit_depth, 8);
  const cv::Mat from_png =
      decodeCompressedColour(png.data(), png.size(), "bgr8; png compressed bgr8");
  EXPECT_EQ(cv::norm(from_png, rgb, cv::NORM_INF), 0.0);  // lossless
  // Old bags' bare "png", and an RGB buffer handed to the encoder as it is ("rgb8" target).
  EXPECT_EQ(cv::norm(decodeCompressedColour(png.data(), png.size(), "png"), rgb, cv::NORM_INF),
            0.0);
  const Bytes png_rgb = encode(".png", rgb);
  EXPECT_EQ(
      cv::norm(decodeCompressedColour(png_rgb.data(), png_rgb.size(), "rgb8; png compressed rgb8"),
               rgb, cv::NORM_INF),
      0.0);

  // 16-bit PNG colour and BGRA: scaled to 8 bit / alpha dropped.
  cv::Mat bgr16;
  bgr.convertTo(bgr16, CV_16U, 256.0);
  const Bytes png16 = encode(".png", bgr16);
  EXPECT_EQ(peekCompressedHeader(png16.data(), png16.size()).bit_depth, 16);
  EXPECT_EQ(
      cv::norm(decodeCompressedColour(png16.data(), png16.size(), "rgb16; png compressed bgr16"),
               rgb, cv::NORM_INF),
      0.0);
  cv::Mat bgra;
  cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
  const Bytes png4 = encode(".png", bgra);
  EXPECT_EQ(peekCompressedHeader(png4.data(), png4.size()).channels, 4);
  EXPECT_EQ(
      cv::norm(decodeCompressedColour(png4.data(), png4.size(), "bgra8; png compressed bgra8"), rgb,
               cv::NORM_INF),
      0.0);
}

TEST(CompressedImage, MonoIsReplicatedGrey) {
  cv::Mat grey;
  cv::cvtColor(testCardBgr(40, 30), grey, cv::COLOR_BGR2GRAY);
  cv::Mat grey_rgb;
  cv::cvtColor(grey, grey_rgb, cv::COLOR_GRAY2RGB);
  for (const std::string ext : {".jpg", ".png"}) {
    const Bytes data = encode(ext, grey);
    EXPECT_EQ(peekCompressedHeader(data.data(), data.size()).channels, 1) << ext;
    const std::string format =
        std::string("mono8; ") + (ext == ".jpg" ? "jpeg" : "png") + " compressed ";
    const cv::Mat rgb = decodeCompressedColour(data.data(), data.size(), format);
    ASSERT_EQ(rgb.type(), CV_8UC3) << ext;
    EXPECT_LT(meanAbsDiff(rgb, grey_rgb), ext == ".jpg" ? 2.0 : 1e-9) << ext;
    std::vector<cv::Mat> planes;
    cv::split(rgb, planes);
    EXPECT_EQ(cv::norm(planes[0], planes[2], cv::NORM_INF), 0.0) << ext;
  }
}

TEST(CompressedImage, TruncatedDataIsRejectedWithNamedErrors) {
  const cv::Mat bgr = testCardBgr(64, 48);
  const Bytes jpeg = encode(".jpg", bgr);
  for (const std::size_t keep : {jpeg.size() - 2, jpeg.size() / 2, std::size_t{300}}) {
    const Bytes cut(jpeg.begin(), jpeg.begin() + static_cast<long>(keep));
    expectError([&] { decodeCompressedColour(cut.data(), cut.size(), "jpeg"); }, "truncated");
  }
  const Bytes header_only(jpeg.begin(), jpeg.begin() + 40);
  expectError([&] { peekCompressedHeader(header_only.data(), header_only.size()); },
              "JPEG (40 bytes): truncated");

  const Bytes png = encode(".png", bgr);
  for (const std::size_t keep :
       {png.size() - 1, png.size() - 12, png.size() / 2, std::size_t{30}}) {
    const Bytes cut(png.begin(), png.begin() + static_cast<long>(keep));
    expectError([&] { decodeCompressedColour(cut.data(), cut.size(), "png"); }, "PNG (");
    expectError([&] { peekCompressedHeader(cut.data(), cut.size()); }, "truncated");
  }
  expectError([] { peekCompressedHeader(nullptr, 0); }, "0 bytes, too short");
}

TEST(CompressedImage, CorruptDataIsRejectedWithNamedErrors) {
  const cv::Mat bgr = testCardBgr(64, 48);
  // Neither signature.
  Bytes junk(200, 0x42);
  expectError([&] { decodeCompressedColour(junk.data(), junk.size(), "jpeg"); },
              "expected a JPEG (FF D8) or PNG");
  // A codec other than the format's.
  const Bytes png = encode(".png", bgr);
  expectError([&] { decodeCompressedColour(png.data(), png.size(), "rgb8; jpeg compressed bgr8"); },
              "says jpeg, but the data is a 64x48 png");
  // A PNG whose image data is garbage: libpng fails, named.
  Bytes bad_idat = png;
  for (std::size_t i = 60; i + 20 < bad_idat.size(); ++i) bad_idat[i] ^= 0x5A;
  expectError([&] { decodeCompressedColour(bad_idat.data(), bad_idat.size(), "png"); },
              "decoding 64x48 png (3 channels, 8-bit) failed (corrupt data)");
  // A JPEG whose frame header lies about the size: either the header check or the decoded size
  // check refuses it, never a silently different image.
  Bytes jpeg = encode(".jpg", bgr);
  std::size_t sof = 2;
  while (!(jpeg[sof] == 0xFF && jpeg[sof + 1] == 0xC0)) ++sof;
  jpeg[sof + 5] = 0;  // height high byte
  jpeg[sof + 6] = 0;  // height low byte -> 0 (DNL)
  expectError([&] { decodeCompressedColour(jpeg.data(), jpeg.size(), "jpeg"); },
              "height 0 (defined later by a DNL marker) is not supported");
  // Entropy data replaced by a marker-free junk run ending with EOI: libjpeg fails or the size
  // differs; a carve::Error either way.
  Bytes no_scan = encode(".jpg", bgr);
  std::size_t sos = 2;
  while (!(no_scan[sos] == 0xFF && no_scan[sos + 1] == 0xDA)) ++sos;
  no_scan.resize(sos + 4);  // SOS marker with a length but no segment
  no_scan.push_back(0xFF);
  no_scan.push_back(0xD9);
  EXPECT_THROW(decodeCompressedColour(no_scan.data(), no_scan.size(), "jpeg"), Error);
}

TEST(CompressedImage, DecompressionBombIsRejectedBeforeDecoding) {
  // A valid 16x16 PNG whose IHDR then claims 100000 x 100000 (10 Gpx, 30 GB as RGB): the peek
  // refuses it by the image limits, before libpng sees it (which would allocate).
  Bytes png = encode(".png", testCardBgr(16, 16));
  putBe32(png, 16, 100000);
  putBe32(png, 20, 100000);
  expectError([&] { peekCompressedHeader(png.data(), png.size()); },
              "PNG 100000x100000: more than 67108864 pixels");
  expectError([&] { decodeCompressedColour(png.data(), png.size(), "png"); }, "PNG 100000x100000");
  putBe32(png, 16, 64000);  // 8:1 aspect and beyond
  putBe32(png, 20, 4);
  expectError([&] { peekCompressedHeader(png.data(), png.size()); }, "aspect ratio 16000:1");
  // The same for a JPEG frame header claiming 65535 x 65535.
  Bytes jpeg = encode(".jpg", testCardBgr(16, 16));
  std::size_t sof = 2;
  while (!(jpeg[sof] == 0xFF && jpeg[sof + 1] == 0xC0)) ++sof;
  for (int i = 5; i <= 8; ++i) jpeg[sof + i] = 0xFF;
  expectError([&] { decodeCompressedColour(jpeg.data(), jpeg.size(), "jpeg"); },
              "JPEG 65535x65535: more than 67108864 pixels");
}

// compressed_depth_image_transport's payload: {int32 format; float A, B} then a PNG.
Bytes compressedDepth(std::int32_t format, float a, float b, const cv::Mat& png_image) {
  Bytes out(12);
  std::memcpy(out.data(), &format, 4);
  std::memcpy(out.data() + 4, &a, 4);
  std::memcpy(out.data() + 8, &b, 4);
  const Bytes png = encode(".png", png_image);
  out.insert(out.end(), png.begin(), png.end());
  return out;
}

TEST(CompressedImage, CompressedDepth16UC1RoundTrip) {
  cv::Mat mm(30, 40, CV_16UC1);
  for (int v = 0; v < mm.rows; ++v)
    for (int u = 0; u < mm.cols; ++u) mm.at<std::uint16_t>(v, u) = 500 + 37 * u + 11 * v;
  mm.at<std::uint16_t>(3, 4) = 0;  // invalid
  const Bytes data = compressedDepth(0, 0.0f, 0.0f, mm);
  const cv::Mat depth =
      decodeCompressedDepth(data.data(), data.size(), "16UC1; compressedDepth png");
  ASSERT_EQ(depth.type(), CV_32FC1);
  ASSERT_EQ(depth.size(), mm.size());
  EXPECT_TRUE(std::isnan(depth.at<float>(3, 4)));
  EXPECT_FLOAT_EQ(depth.at<float>(10, 20), (500 + 37 * 20 + 11 * 10) * 1e-3f);
  // The compressed plugin on a 16UC1 image: a bare 16-bit PNG.
  const Bytes png = encode(".png", mm);
  const cv::Mat plain = decodeCompressedDepth(png.data(), png.size(), "16UC1; png compressed ");
  EXPECT_FLOAT_EQ(plain.at<float>(10, 20), depth.at<float>(10, 20));

  expectError([&] { decodeCompressedDepth(data.data(), 12, "16UC1; compressedDepth png"); },
              "12 bytes, expected a 12-byte header followed by a PNG");
  const Bytes cut(data.begin(), data.end() - 5);
  expectError([&] { decodeCompressedDepth(cut.data(), cut.size(), "16UC1; compressedDepth"); },
              "truncated");
  const Bytes jpeg = encode(".jpg", testCardBgr(8, 8));
  expectError([&] { decodeCompressedDepth(jpeg.data(), jpeg.size(), "16UC1; jpeg compressed "); },
              "JPEG is lossy");
  cv::Mat eight(30, 40, CV_8UC1, cv::Scalar(7));
  const Bytes eight_bit = compressedDepth(0, 0.0f, 0.0f, eight);
  expectError(
      [&] { decodeCompressedDepth(eight_bit.data(), eight_bit.size(), "16UC1; compressedDepth"); },
      "expected a 16-bit grey PNG, got a 40x30 png (1 channels, 8-bit)");
  expectError([&] { decodeCompressedDepth(data.data(), data.size(), "rgb8; compressedDepth"); },
              "encoding 'rgb8', expected 16UC1, mono16 or 32FC1");
  expectError([&] { decodeCompressedColour(data.data(), data.size(), "16UC1; compressedDepth"); },
              "is a depth format");
}

TEST(CompressedImage, CompressedDepth32FC1InverseDepthRoundTrip) {
  // Quantised as compressed_depth_image_transport does with its defaults (depth_quantization
  // 100, depth_max 10 m): A = q (q + 1), B = 1 - A / max, v = A / d + B truncated; v = 0 invalid.
  const float q = 100.0f, max_m = 10.0f;
  const float a = q * (q + 1.0f), b = 1.0f - a / max_m;
  cv::Mat truth(24, 32, CV_32FC1);
  cv::Mat inv(truth.size(), CV_16UC1);
  for (int v = 0; v < truth.rows; ++v) {
    for (int u = 0; u < truth.cols; ++u) {
      const float d = 0.4f + 0.3f * u + 0.02f * v;  // 0.4 .. 10.2 m: the far ones beyond max
      truth.at<float>(v, u) = d;
      inv.at<std::uint16_t>(v, u) = d < max_m ? static_cast<std::uint16_t>(a / d + b) : 0;
    }
  }
  const Bytes data = compressedDepth(0, a, b, inv);
  const cv::Mat depth =
      decodeCompressedDepth(data.data(), data.size(), "32FC1; compressedDepth png");
  ASSERT_EQ(depth.type(), CV_32FC1);
  int valid = 0;
  for (int v = 0; v < truth.rows; ++v) {
    for (int u = 0; u < truth.cols; ++u) {
      const float d = truth.at<float>(v, u);
      const float got = depth.at<float>(v, u);
      if (d >= max_m) {
        EXPECT_TRUE(std::isnan(got)) << u << "," << v;
        continue;
      }
      ++valid;
      // One quantisation step of inverse depth is d^2 / A metres.
      EXPECT_NEAR(got, d, d * d / a + 1e-4f) << u << "," << v;
    }
  }
  EXPECT_GT(valid, 600);
  expectError(
      [&] {
        const Bytes bad = compressedDepth(-1, a, b, inv);
        decodeCompressedDepth(bad.data(), bad.size(), "32FC1; compressedDepth png");
      },
      "header format -1, expected 0 (inverse depth)");
  expectError(
      [&] {
        const Bytes bad = compressedDepth(0, std::numeric_limits<float>::quiet_NaN(), b, inv);
        decodeCompressedDepth(bad.data(), bad.size(), "32FC1; compressedDepth png");
      },
      "quantisation parameters");
}

}  // namespace
}  // namespace carve
