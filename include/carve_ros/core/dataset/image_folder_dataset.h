#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "carve_ros/core/dataset/dataset.h"

namespace carve::dataset {

// A folder of png/jpg/jpeg images in name order ("images:DIR"). No ground truth except the
// intrinsics, when given or when the folder holds intrinsics.txt.
class ImageFolderDataset : public Dataset {
 public:
  struct Config {
    std::filesystem::path directory;
    double fps = 30.0;  // stamps = index / fps
    // Explicit intrinsics (width/height filled from each image); else DIR/intrinsics.txt if
    // present; else none.
    std::optional<geometry::PinholeCamera> camera;
    std::filesystem::path intrinsics_file;  // overrides DIR/intrinsics.txt when set
    std::string validate() const;
  };

  explicit ImageFolderDataset(const Config& config);
  std::size_t size() const override { return files_.size(); }
  Frame frame(std::size_t index) const override;
  std::string description() const override;

 private:
  const Config config_;
  std::vector<std::filesystem::path> files_;
  std::optional<geometry::PinholeCamera> camera_;
};

}  // namespace carve::dataset
