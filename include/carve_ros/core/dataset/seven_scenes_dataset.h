#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "carve_ros/core/dataset/dataset.h"

namespace carve::dataset {

// Microsoft 7-Scenes layout ("7scenes:DIR"): frame-NNNNNN.color.{jpg,png}, .depth.png (uint16
// mm, 0 and 65535 invalid), .pose.txt (4x4 camera-to-world) and camera-intrinsics.txt (3x3).
// Depth and pose are optional per frame; stamps = NNNNNN / fps.
class SevenScenesDataset : public Dataset {
 public:
  struct Config {
    std::filesystem::path directory;
    double fps = 30.0;
    // Used when camera-intrinsics.txt is absent (the dataset's published values).
    geometry::PinholeCamera default_camera{585.0, 585.0, 320.0, 240.0, 640, 480};
    std::string validate() const;
  };

  explicit SevenScenesDataset(const Config& config);
  std::size_t size() const override { return entries_.size(); }
  Frame frame(std::size_t index) const override;
  std::string description() const override;

 private:
  struct Entry {
    std::int64_t number = 0;
    std::filesystem::path color;
    std::string stem;  // DIR/frame-NNNNNN
  };
  const Config config_;
  std::vector<Entry> entries_;
  geometry::PinholeCamera camera_;
};

}  // namespace carve::dataset
