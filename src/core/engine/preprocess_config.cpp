#include "carve_ros/core/engine/preprocess_config.h"

namespace carve::engine {

const EnumNames<PreprocessMode>& preprocessModeNames() {
  static const EnumNames<PreprocessMode> names = {{"crop", PreprocessMode::kCrop},
                                                  {"pad", PreprocessMode::kPad}};
  return names;
}

PreprocessMode preprocessModeFromString(const std::string& name) {
  return enumFromName(preprocessModeNames(), name, "preprocess mode");
}

const char* preprocessModeName(PreprocessMode mode) {
  return mode == PreprocessMode::kCrop ? "crop" : "pad";
}

std::string PreprocessConfig::validate() const {
  if (patch_size_px <= 0) return "patch_size_px must be > 0, got " + std::to_string(patch_size_px);
  if (target_size_px < patch_size_px || target_size_px % patch_size_px != 0) {
    return "target_size_px must be a positive multiple of patch_size_px (" +
           std::to_string(patch_size_px) + "), got " + std::to_string(target_size_px);
  }
  return {};
}

}  // namespace carve::engine
