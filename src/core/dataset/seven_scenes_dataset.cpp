#include "carve_ros/core/dataset/seven_scenes_dataset.h"

#include <algorithm>
#include <cmath>
#include <regex>

#include "carve_ros/core/common/error.h"
#include "internal/dataset_io.h"

namespace carve::dataset {

std::string SevenScenesDataset::Config::validate() const {
  if (!(fps > 0.0)) return "fps must be > 0, got " + std::to_string(fps);
  return {};
}

SevenScenesDataset::SevenScenesDataset(const Config& config) : config_(config) {
  if (const auto error = config_.validate(); !error.empty()) {
    throw Error("7scenes:" + config_.directory.string() + ": " + error);
  }
  if (!std::filesystem::is_directory(config_.directory)) {
    throw Error("7scenes: " + config_.directory.string() + " is not a directory");
  }
  const std::regex pattern(R"(frame-(\d+)\.color\.(jpg|png))");
  for (const auto& entry : std::filesystem::directory_iterator(config_.directory)) {
    std::smatch match;
    const std::string name = entry.path().filename().string();
    if (std::regex_match(name, match, pattern)) {
      entries_.push_back(Entry{std::stoll(match[1].str()), entry.path(),
                               (config_.directory / ("frame-" + match[1].str())).string()});
    }
  }
  std::sort(entries_.begin(), entries_.end(),
            [](const Entry& a, const Entry& b) { return a.number < b.number; });
  if (entries_.empty()) {
    throw Error("7scenes: no frame-NNNNNN.color.jpg files in " + config_.directory.string());
  }
  const auto intrinsics = config_.directory / "camera-intrinsics.txt";
  camera_ = std::filesystem::exists(intrinsics) ? internal::readIntrinsicsFile(intrinsics)
                                                : config_.default_camera;
}

Frame SevenScenesDataset::frame(std::size_t index) const {
  if (index >= entries_.size()) {
    throw Error("7scenes: frame " + std::to_string(index) + " out of range (size " +
                std::to_string(entries_.size()) + ")");
  }
  const Entry& entry = entries_[index];
  Frame frame;
  frame.index = static_cast<std::int64_t>(index);
  frame.stamp_ns = std::llround(1e9 * static_cast<double>(entry.number) / config_.fps);
  frame.name = entry.color.filename().string();
  frame.rgb = internal::readRgb(entry.color);
  const std::filesystem::path depth = entry.stem + ".depth.png";
  if (std::filesystem::exists(depth)) {
    frame.ground_truth.depth_m = internal::readDepthPng(depth, 1000.0, true);
  }
  const std::filesystem::path pose = entry.stem + ".pose.txt";
  if (std::filesystem::exists(pose)) {
    frame.ground_truth.T_W_C = internal::readPoseMatrix(pose);  // nullopt when inf/nan
  }
  auto camera = camera_;
  camera.width = frame.rgb.cols;
  camera.height = frame.rgb.rows;
  frame.ground_truth.camera = camera;
  return frame;
}

std::string SevenScenesDataset::description() const {
  return "7scenes:" + config_.directory.string() + " (" + std::to_string(entries_.size()) +
         " frames)";
}

}  // namespace carve::dataset
