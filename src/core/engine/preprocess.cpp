#include "carve_ros/core/engine/preprocess.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/image_limits.h"

namespace carve::engine {
namespace {

// Fixed-point format of PIL's 8-bit resampler: 32 bits minus 8 for the pixel minus 2 for the
// overshoot of a kernel with negative lobes.
constexpr int kPrecisionBits = 22;

// Keys' cubic convolution kernel with a = -0.5 (PIL's BICUBIC), support 2.
double cubic(double x) {
  constexpr double a = -0.5;
  x = std::abs(x);
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0;
  if (x < 2.0) return (((x - 5.0) * x + 8.0) * x - 4.0) * a;
  return 0.0;
}

// For each output sample: the first input sample it reads, how many, and their fixed-point
// weights (`taps` per output, zero-padded).
struct Taps {
  int taps = 0;
  std::vector<int> first;
  std::vector<int> count;
  std::vector<std::int32_t> weights;
};

Taps computeTaps(int in_size, int out_size) {
  const double scale = static_cast<double>(in_size) / out_size;
  // Downscaling widens the kernel by the scale factor: that is the antialiasing.
  const double kernel_scale = std::max(scale, 1.0);
  const double support = 2.0 * kernel_scale;
  Taps result;
  result.taps = static_cast<int>(std::ceil(support)) * 2 + 1;
  result.first.resize(out_size);
  result.count.resize(out_size);
  result.weights.assign(static_cast<std::size_t>(out_size) * result.taps, 0);
  std::vector<double> w(result.taps);
  for (int i = 0; i < out_size; ++i) {
    const double center = (i + 0.5) * scale;
    // Truncation towards zero, then clamping, exactly as PIL bounds the window.
    const int lo = std::max(static_cast<int>(center - support + 0.5), 0);
    const int hi = std::min(static_cast<int>(center + support + 0.5), in_size);
    const int n = hi - lo;
    double sum = 0.0;
    for (int j = 0; j < n; ++j) {
      w[j] = cubic((j + lo - center + 0.5) / kernel_scale);
      sum += w[j];
    }
    std::int32_t* out = &result.weights[static_cast<std::size_t>(i) * result.taps];
    for (int j = 0; j < n; ++j) {
      const double v = (sum != 0.0 ? w[j] / sum : w[j]) * (1 << kPrecisionBits);
      out[j] = static_cast<std::int32_t>(v < 0.0 ? v - 0.5 : v + 0.5);  // half away from zero
    }
    result.first[i] = lo;
    result.count[i] = n;
  }
  return result;
}

inline std::uint8_t toPixel(std::int32_t accumulator) {
  const std::int32_t v = accumulator >> kPrecisionBits;  // arithmetic shift: floor
  return static_cast<std::uint8_t>(std::clamp(v, 0, 255));
}

// Horizontal pass over input rows [row_begin, row_end).
cv::Mat resampleRows(const cv::Mat& in, int width, int row_begin, int row_end) {
  const int channels = in.channels();
  const Taps t = computeTaps(in.cols, width);
  cv::Mat out(row_end - row_begin, width, in.type());
  for (int y = row_begin; y < row_end; ++y) {
    const std::uint8_t* src = in.ptr<std::uint8_t>(y);
    std::uint8_t* dst = out.ptr<std::uint8_t>(y - row_begin);
    for (int x = 0; x < width; ++x) {
      const std::int32_t* k = &t.weights[static_cast<std::size_t>(x) * t.taps];
      const std::uint8_t* s = src + static_cast<std::ptrdiff_t>(t.first[x]) * channels;
      for (int c = 0; c < channels; ++c) {
        std::int32_t acc = 1 << (kPrecisionBits - 1);  // rounds the final shift
        for (int j = 0; j < t.count[x]; ++j) acc += s[j * channels + c] * k[j];
        dst[x * channels + c] = toPixel(acc);
      }
    }
  }
  return out;
}

// Vertical pass; `t.first` is relative to the first row of `in`.
cv::Mat resampleColumns(const cv::Mat& in, const Taps& t, int height) {
  const int row_elems = in.cols * in.channels();
  cv::Mat out(height, in.cols, in.type());
  std::vector<std::int32_t> acc(row_elems);
  for (int y = 0; y < height; ++y) {
    std::fill(acc.begin(), acc.end(), 1 << (kPrecisionBits - 1));
    const std::int32_t* k = &t.weights[static_cast<std::size_t>(y) * t.taps];
    for (int j = 0; j < t.count[y]; ++j) {
      const std::uint8_t* src = in.ptr<std::uint8_t>(t.first[y] + j);
      for (int e = 0; e < row_elems; ++e) acc[e] += src[e] * k[j];
    }
    std::uint8_t* dst = out.ptr<std::uint8_t>(y);
    for (int e = 0; e < row_elems; ++e) dst[e] = toPixel(acc[e]);
  }
  return out;
}

std::string matTypeName(const cv::Mat& image) { return cv::typeToString(image.type()); }

}  // namespace

int roundHalfEven(double value) { return static_cast<int>(std::nearbyint(value)); }

cv::Mat toRgb8(const cv::Mat& image) {
  if (image.empty()) throw Error("image is empty (expected an 8- or 16-bit RGB/RGBA/grey image)");
  switch (image.type()) {
    case CV_8UC3:
      return image;
    case CV_8UC1: {
      cv::Mat rgb;
      cv::cvtColor(image, rgb, cv::COLOR_GRAY2RGB);
      return rgb;
    }
    case CV_16UC1: {
      cv::Mat grey;
      cv::min(image, 255.0, grey);  // PIL saturates I;16 at 255 when converting to RGB
      grey.convertTo(grey, CV_8U);
      cv::Mat rgb;
      cv::cvtColor(grey, rgb, cv::COLOR_GRAY2RGB);
      return rgb;
    }
    case CV_16UC3:
    case CV_16UC4: {
      // PIL decodes 16-bit colour PNGs by their most significant byte.
      cv::Mat high(image.size(), CV_MAKETYPE(CV_8U, image.channels()));
      const int elems = image.cols * image.channels();
      for (int y = 0; y < image.rows; ++y) {
        const std::uint16_t* src = image.ptr<std::uint16_t>(y);
        std::uint8_t* dst = high.ptr<std::uint8_t>(y);
        for (int e = 0; e < elems; ++e) dst[e] = static_cast<std::uint8_t>(src[e] >> 8);
      }
      return toRgb8(high);
    }
    case CV_8UC4: {
      // PIL's alpha_composite over opaque white, in its integer arithmetic (7 extra bits,
      // division by 255 as (v + (v >> 8)) >> 8).
      cv::Mat rgb(image.size(), CV_8UC3);
      for (int y = 0; y < image.rows; ++y) {
        const std::uint8_t* src = image.ptr<std::uint8_t>(y);
        std::uint8_t* dst = rgb.ptr<std::uint8_t>(y);
        for (int x = 0; x < image.cols; ++x, src += 4, dst += 3) {
          const std::uint32_t alpha = src[3];
          for (int c = 0; c < 3; ++c) {
            if (alpha == 0) {
              dst[c] = 255;
              continue;
            }
            const std::uint32_t v = (src[c] * alpha + 255u * (255u - alpha)) * 128u + (128u << 7);
            dst[c] = static_cast<std::uint8_t>((((v >> 8) + v) >> 8) >> 7);
          }
        }
      }
      return rgb;
    }
    default:
      throw Error("image type " + matTypeName(image) +
                  " is not supported (expected 8UC3 RGB, 8UC4 RGBA, 8UC1 or 16UC1 grey)");
  }
}

cv::Mat resizeBicubicPil(const cv::Mat& image, int width, int height) {
  if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) {
    throw Error("resizeBicubicPil: image type " + matTypeName(image) +
                " is not supported (expected 8UC1 or 8UC3)");
  }
  if (width <= 0 || height <= 0 || image.empty()) {
    throw Error("resizeBicubicPil: cannot resize " + std::to_string(image.cols) + "x" +
                std::to_string(image.rows) + " to " + std::to_string(width) + "x" +
                std::to_string(height));
  }
  const bool horizontal = width != image.cols;
  const bool vertical = height != image.rows;
  if (!horizontal && !vertical) return image.clone();
  Taps vertical_taps = computeTaps(image.rows, height);
  // Only the rows the vertical pass will read go through the horizontal pass.
  const int row_begin = vertical_taps.first.front();
  const int row_end = vertical_taps.first.back() + vertical_taps.count.back();
  cv::Mat mid = image;
  if (horizontal) {
    mid = resampleRows(image, width, row_begin, row_end);
    for (int& first : vertical_taps.first) first -= row_begin;
  }
  if (!vertical) return mid;
  return resampleColumns(mid, vertical_taps, height);
}

PreprocessedImage preprocessImage(const cv::Mat& image, const PreprocessConfig& config) {
  if (const std::string error = config.validate(); !error.empty()) {
    throw Error("PreprocessConfig: " + error);
  }
  const cv::Mat rgb = toRgb8(image);
  // Crop mode scales the width to the target before cropping the height, so a tall image
  // (2x20000) would first become 518 x 5.18 M, 8 GB (review B9): refuse beyond 8:1 first.
  if (config.mode == PreprocessMode::kCrop &&
      static_cast<std::int64_t>(rgb.rows) > std::int64_t{kMaxImageAspectRatio} * rgb.cols) {
    throw Error("preprocessImage: image " + std::to_string(rgb.cols) + "x" +
                std::to_string(rgb.rows) + " is taller than " +
                std::to_string(kMaxImageAspectRatio) + ":1 (crop mode would resize it to " +
                std::to_string(config.target_size_px) + " wide before cropping)");
  }
  const int w = rgb.cols;
  const int h = rgb.rows;
  const int target = config.target_size_px;
  const int patch = config.patch_size_px;
  int new_w = target;
  int new_h = target;
  // Same operation order as the reference, so the rounding of exact halves agrees.
  if (config.mode == PreprocessMode::kCrop || w >= h) {
    new_h = roundHalfEven(h * (static_cast<double>(target) / w) / patch) * patch;
  } else {
    new_w = roundHalfEven(w * (static_cast<double>(target) / h) / patch) * patch;
  }
  if (new_w <= 0 || new_h <= 0) {
    throw Error("image of " + std::to_string(w) + "x" + std::to_string(h) +
                " is too elongated: it would resize to " + std::to_string(new_w) + "x" +
                std::to_string(new_h));
  }
  PreprocessedImage out;
  PreprocessInfo& info = out.info;
  info.original_width = w;
  info.original_height = h;
  info.resized_width = new_w;
  info.resized_height = new_h;
  cv::Mat resized = resizeBicubicPil(rgb, new_w, new_h);
  if (config.mode == PreprocessMode::kCrop && new_h > target) {
    const int start_y = (new_h - target) / 2;
    resized = resized.rowRange(start_y, start_y + target).clone();
    info.offset_y = start_y;
  } else if (config.mode == PreprocessMode::kPad) {
    const int pad_h = target - new_h;
    const int pad_w = target - new_w;
    const int top = pad_h / 2;
    const int left = pad_w / 2;
    if (pad_h > 0 || pad_w > 0) {
      // 1.0 in the reference's float image is exactly 255 / 255.
      cv::copyMakeBorder(resized, resized, top, pad_h - top, left, pad_w - left,
                         cv::BORDER_CONSTANT, cv::Scalar::all(255));
    }
    info.offset_x = -left;
    info.offset_y = -top;
  }
  info.network_width = resized.cols;
  info.network_height = resized.rows;
  out.rgb = resized;
  return out;
}

std::vector<PreprocessedImage> preprocessImages(const std::vector<cv::Mat>& images,
                                                const PreprocessConfig& config) {
  if (images.empty()) throw Error("preprocessImages: at least one image is required");
  std::vector<PreprocessedImage> out;
  out.reserve(images.size());
  int max_w = 0;
  int max_h = 0;
  for (std::size_t i = 0; i < images.size(); ++i) {
    try {
      out.push_back(preprocessImage(images[i], config));
    } catch (const Error& e) {
      throw Error("frame " + std::to_string(i) + ": " + e.what());
    }
    max_w = std::max(max_w, out.back().rgb.cols);
    max_h = std::max(max_h, out.back().rgb.rows);
  }
  for (PreprocessedImage& image : out) {
    const int pad_h = max_h - image.rgb.rows;
    const int pad_w = max_w - image.rgb.cols;
    if (pad_h == 0 && pad_w == 0) continue;
    const int top = pad_h / 2;
    const int left = pad_w / 2;
    cv::copyMakeBorder(image.rgb, image.rgb, top, pad_h - top, left, pad_w - left,
                       cv::BORDER_CONSTANT, cv::Scalar::all(255));
    image.info.offset_x -= left;
    image.info.offset_y -= top;
    image.info.network_width = max_w;
    image.info.network_height = max_h;
  }
  return out;
}

cv::Mat loadImageRgb(const std::string& path) {
  // IMREAD_UNCHANGED keeps alpha and 16 bits and, like PIL, ignores the EXIF orientation.
  cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (image.empty()) throw Error("image '" + path + "': cannot read or decode");
  if (image.channels() == 3) {
    cv::cvtColor(image, image, cv::COLOR_BGR2RGB);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, image, cv::COLOR_BGRA2RGBA);
  } else if (image.channels() != 1) {
    throw Error("image '" + path + "': " + std::to_string(image.channels()) +
                " channels (expected 1, 3 or 4)");
  }
  return image;
}

}  // namespace carve::engine
