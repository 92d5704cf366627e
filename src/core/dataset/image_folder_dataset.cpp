#include "carve_ros/core/dataset/image_folder_dataset.h"

#include <algorithm>
#include <cmath>

#include "carve_ros/core/common/error.h"
#include "internal/dataset_io.h"

namespace carve::dataset {

std::string ImageFolderDataset::Config::validate() const {
  if (!(fps > 0.0)) return "fps must be > 0, got " + std::to_string(fps);
  if (camera && (!(camera->fx > 0.0) || !(camera->fy > 0.0))) {
    return "intrinsics fx, fy must be > 0";
  }
  return {};
}

ImageFolderDataset::ImageFolderDataset(const Config& config) : config_(config) {
  if (const auto error = config_.validate(); !error.empty()) {
    throw Error("images:" + config_.directory.string() + ": " + error);
  }
  if (!std::filesystem::is_directory(config_.directory)) {
    throw Error("images: " + config_.directory.string() + " is not a directory");
  }
  for (const auto& entry : std::filesystem::directory_iterator(config_.directory)) {
    if (entry.is_regular_file() && internal::hasImageExtension(entry.path())) {
      files_.push_back(entry.path());
    }
  }
  std::sort(files_.begin(), files_.end());
  if (files_.empty()) {
    throw Error("images: no png/jpg/jpeg files in " + config_.directory.string());
  }
  camera_ = config_.camera;
  if (!camera_) {
    const auto file = config_.intrinsics_file.empty() ? config_.directory / "intrinsics.txt"
                                                      : config_.intrinsics_file;
    if (!config_.intrinsics_file.empty() || std::filesystem::exists(file)) {
      camera_ = internal::readIntrinsicsFile(file);
    }
  }
}

Frame ImageFolderDataset::frame(std::size_t index) const {
  if (index >= files_.size()) {
    throw Error("images: frame " + std::to_string(index) + " out of range (size " +
                std::to_string(files_.size()) + ")");
  }
  Frame frame;
  frame.index = static_cast<std::int64_t>(index);
  frame.stamp_ns = std::llround(1e9 * static_cast<double>(index) / config_.fps);
  frame.name = files_[index].filename().string();
  frame.rgb = internal::readRgb(files_[index]);
  if (camera_) {
    auto camera = *camera_;
    camera.width = frame.rgb.cols;
    camera.height = frame.rgb.rows;
    frame.ground_truth.camera = camera;
  }
  return frame;
}

std::string ImageFolderDataset::description() const {
  return "images:" + config_.directory.string() + " (" + std::to_string(files_.size()) + " frames)";
}

}  // namespace carve::dataset
