#pragma once

#include <vector>

#include <ATen/core/Tensor.h>
#include <opencv2/core.hpp>

#include "carve_ros/core/engine/preprocess.h"

namespace carve::engine {

// [S,3,H,W] float32 in [0,1] (value / 255, as torchvision's ToTensor) from same-sized frames.
at::Tensor imagesToTensor(const std::vector<PreprocessedImage>& images);

// The inverse for a [3,H,W] tensor in [0,1]: CV_8UC3 RGB, rounded to the nearest level.
cv::Mat tensorToRgb8(const at::Tensor& image);

}  // namespace carve::engine
