#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "carve_ros/core/dataset/dataset.h"

namespace carve::dataset {

namespace internal {
class RosbagReader;
}

// A ROS 1 bag read without ROS ("bag:FILE"): one frame per message on the image topic
// (sensor_msgs/Image rgb8/bgr8/mono8), with optional ground truth: depth (16UC1 mm or 32FC1 m)
// and the world_frame -> gt_frame transform from /tf (a direct transform, no chaining) by
// nearest header stamp within max_dt_s, and intrinsics from the nearest CameraInfo.
class BagDataset : public Dataset {
 public:
  struct Config {
    std::filesystem::path file;
    std::string image_topic;  // empty: the only/first Image topic without "depth" in its name
    std::string depth_topic;  // empty: an Image topic with "depth" in its name; "none": off
    std::string info_topic;   // empty: the CameraInfo topic beside the image topic; "none": off
    std::string gt_frame = "camera_gt";
    std::string world_frame = "world";
    double max_dt_s = 0.02;
    std::string validate() const;
  };

  explicit BagDataset(const Config& config);
  ~BagDataset() override;
  std::size_t size() const override;
  Frame frame(std::size_t index) const override;
  std::string description() const override;

 private:
  struct Stamped;  // a message ref with its header stamp
  const Config config_;
  std::unique_ptr<internal::RosbagReader> reader_;
  std::string image_topic_, depth_topic_, info_topic_;
  std::vector<Stamped> images_, depths_;
  std::vector<std::int64_t> depth_stamps_, info_stamps_, tf_stamps_;
  std::vector<geometry::PinholeCamera> infos_;
  std::vector<Eigen::Isometry3d> tf_poses_;
};

}  // namespace carve::dataset
