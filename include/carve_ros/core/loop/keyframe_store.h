#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/common/frame.h"
#include "carve_ros/core/stream/frame_output.h"
#include "carve_ros/core/stream/window_aligner.h"

namespace carve::loop {

struct KeyframeStoreConfig {
  // The oldest keyframes are dropped beyond this many: loops reach back this far at most.
  // About 0.3 MB each for a 640x480 camera (JPEG image + half-resolution depth/confidence in
  // 16-bit floats), plus 0.6 MB when the frame carries ground-truth depth (datasets).
  std::size_t max_keyframes = 1000;
  int jpeg_quality = 95;

  std::string validate() const;  // empty = ok, else names the offending field(s)
};

// A keyframe kept for loop windows: its input image (to run it through the engine again) and,
// as an anchor, its depth in chain units on a half-network-resolution grid with the chain pose
// it was emitted with (to align a loop window to it).
struct StoredKeyframe {
  std::int64_t keyframe_id = 0;
  std::int64_t stamp_ns = 0;
  int segment = 0;
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();  // as emitted (uncorrected)
  std::vector<std::uint8_t> jpeg;                           // the input image, RGB
  cv::Mat gt_depth_mm;                                      // CV_16UC1, empty without
  Frame meta;                           // the input frame without pixels (name, index, gt pose...)
  cv::Mat depth_half, confidence_half;  // CV_16FC1 (NaN = invalid)
  geometry::PinholeCamera camera_half;  // of the half grid: pixel u is network pixel 2u
};

// Bounded store of the keyframes a loop window may be made of. Not thread-safe.
class KeyframeStore {
 public:
  explicit KeyframeStore(const KeyframeStoreConfig& config = KeyframeStoreConfig{});

  // Stores an emitted output (FrameOutput::source must hold its input image). Ids must
  // increase; throws carve::Error otherwise or when the output lacks its image or camera.
  void add(const stream::FrameOutput& output, int segment);
  void clear();

  const StoredKeyframe* find(std::int64_t keyframe_id) const;
  // The input frame again (JPEG decoded, ground-truth depth restored in metres).
  Frame frame(const StoredKeyframe& keyframe) const;
  // The anchor for WindowAligner: float depth/confidence on the half grid, the emitted pose.
  static stream::AnchorFrame anchor(const StoredKeyframe& keyframe);
  // Ids of the stored keyframes of `segment` within [first, last], ascending.
  std::vector<std::int64_t> idsBetween(std::int64_t first, std::int64_t last, int segment) const;

  std::size_t size() const { return keyframes_.size(); }
  std::size_t memoryBytes() const { return bytes_; }
  const KeyframeStoreConfig& config() const { return config_; }

 private:
  static std::size_t bytesOf(const StoredKeyframe& keyframe);

  const KeyframeStoreConfig config_;
  std::deque<StoredKeyframe> keyframes_;  // ascending ids
  std::size_t bytes_ = 0;
};

// Samples `depth` (of `camera`) on the grid of `target` (the same optical centre and
// orientation, another resolution/crop): nearest neighbour along each target pixel's ray.
// Pixels outside the source are NaN. CV_32FC1 in and out.
cv::Mat resampleToCamera(const cv::Mat& depth, const geometry::PinholeCamera& camera,
                         const geometry::PinholeCamera& target);

// Every second pixel of a network-resolution map (the grid StoredKeyframe::camera_half
// describes).
cv::Mat halfGrid(const cv::Mat& map);
geometry::PinholeCamera halfGridCamera(const geometry::PinholeCamera& network);

}  // namespace carve::loop
