#include "carve_ros/core/engine/image_tensor.h"

#include <cstring>

#include <ATen/ATen.h>

#include "carve_ros/core/common/error.h"

namespace carve::engine {

at::Tensor imagesToTensor(const std::vector<PreprocessedImage>& images) {
  if (images.empty()) throw Error("imagesToTensor: no images");
  const int h = images.front().rgb.rows;
  const int w = images.front().rgb.cols;
  at::Tensor out = at::empty({static_cast<std::int64_t>(images.size()), 3, h, w}, at::kFloat);
  float* dst = out.data_ptr<float>();
  const std::size_t plane = static_cast<std::size_t>(h) * w;
  for (std::size_t s = 0; s < images.size(); ++s) {
    const cv::Mat& rgb = images[s].rgb;
    if (rgb.type() != CV_8UC3 || rgb.rows != h || rgb.cols != w) {
      throw Error("imagesToTensor: frame " + std::to_string(s) + " is " + std::to_string(rgb.cols) +
                  "x" + std::to_string(rgb.rows) + " type " + cv::typeToString(rgb.type()) +
                  ", expected " + std::to_string(w) + "x" + std::to_string(h) + " 8UC3");
    }
    float* frame = dst + s * 3 * plane;
    for (int y = 0; y < h; ++y) {
      const std::uint8_t* row = rgb.ptr<std::uint8_t>(y);
      for (int x = 0; x < w; ++x) {
        for (int c = 0; c < 3; ++c) {
          // float division, as ToTensor's div(255) does.
          frame[c * plane + static_cast<std::size_t>(y) * w + x] =
              static_cast<float>(row[x * 3 + c]) / 255.0f;
        }
      }
    }
  }
  return out;
}

cv::Mat tensorToRgb8(const at::Tensor& image) {
  if (image.dim() != 3 || image.size(0) != 3) {
    throw Error("tensorToRgb8: expected a [3,H,W] tensor, got " + std::to_string(image.dim()) +
                " dims");
  }
  const at::Tensor hwc = (image.detach().to(at::kCPU, at::kFloat).clamp(0, 1) * 255.0f)
                             .round()
                             .to(at::kByte)
                             .permute({1, 2, 0})
                             .contiguous();
  cv::Mat out(static_cast<int>(hwc.size(0)), static_cast<int>(hwc.size(1)), CV_8UC3);
  std::memcpy(out.data, hwc.data_ptr(), hwc.numel());
  return out;
}

}  // namespace carve::engine
