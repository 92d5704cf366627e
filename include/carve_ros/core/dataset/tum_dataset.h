#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "carve_ros/core/dataset/dataset.h"

namespace carve::dataset {

// TUM RGB-D layout ("tum:DIR"): rgb.txt and depth.txt ("timestamp filename"), groundtruth.txt
// ("timestamp tx ty tz qx qy qz qw", camera-to-world). One frame per rgb.txt line; depth and
// pose are associated to it by nearest timestamp within max_dt_s (absent otherwise).
class TumDataset : public Dataset {
 public:
  struct Config {
    std::filesystem::path directory;
    double max_dt_s = 0.02;
    double depth_units_per_m = 5000.0;
    // Used unless DIR/calibration.txt ("fx fy cx cy ...") exists. The TUM default for
    // unrectified Freiburg data; named presets: see tumCameraPreset().
    geometry::PinholeCamera camera{525.0, 525.0, 319.5, 239.5, 640, 480};
    std::string validate() const;
  };

  explicit TumDataset(const Config& config);
  std::size_t size() const override { return entries_.size(); }
  Frame frame(std::size_t index) const override;
  std::string description() const override;

 private:
  struct Entry {
    std::int64_t stamp_ns = 0;
    std::filesystem::path rgb;
    std::optional<std::filesystem::path> depth;
    std::optional<Eigen::Isometry3d> T_W_C;
  };
  const Config config_;
  std::vector<Entry> entries_;
  geometry::PinholeCamera camera_;
};

// "default" (525/525/319.5/239.5), "fr1", "fr2", "fr3" (the TUM calibrations); throws
// carve::Error listing the names.
geometry::PinholeCamera tumCameraPreset(const std::string& name);

}  // namespace carve::dataset
