#pragma once

#include <string>

#include "carve_ros/core/common/enum_names.h"

namespace carve::engine {

// How images become the network's input (preprocess.h does it, on cv::Mat). Torch- and
// OpenCV-free: the network's settings (engine_settings.h) and the LibTorch-only build
// (cmake/standalone_engine) need the names without the image code.

// The reference loader's two layouts (vggt/utils/load_fn.py, load_and_preprocess_images).
enum class PreprocessMode {
  kCrop,  // width -> 518, height -> multiple of 14, centre-cropped to 518 if taller
  kPad,   // longer side -> 518, shorter -> multiple of 14, padded with white to 518x518
};

const EnumNames<PreprocessMode>& preprocessModeNames();  // crop, pad
// The mode called `name`; throws carve::Error listing the names.
PreprocessMode preprocessModeFromString(const std::string& name);
const char* preprocessModeName(PreprocessMode mode);

struct PreprocessConfig {
  PreprocessMode mode = PreprocessMode::kCrop;
  int target_size_px = 518;
  int patch_size_px = 14;
  std::string validate() const;
};

}  // namespace carve::engine
