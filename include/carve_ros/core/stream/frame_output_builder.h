#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "carve_ros/core/common/frame.h"
#include "carve_ros/core/engine/window_prediction.h"
#include "carve_ros/core/geometry/depth_consistency.h"
#include "carve_ros/core/geometry/order_statistics.h"
#include "carve_ros/core/stream/frame_output.h"
#include "carve_ros/core/stream/metric_scale.h"

namespace carve::stream {

namespace internal {
class SeparableBilinearRemap;
}  // namespace internal

enum class DepthResolution { kNetwork, kOriginal };
enum class ConfidenceThreshold { kAbsolute, kPercentile };
// {"network", "original"} and {"absolute", "percentile"}.
const std::vector<std::pair<std::string, DepthResolution>>& depthResolutionNames();
DepthResolution depthResolutionFromName(const std::string& name);
const std::vector<std::pair<std::string, ConfidenceThreshold>>& confidenceThresholdNames();
ConfidenceThreshold confidenceThresholdFromName(const std::string& name);

struct FrameOutputConfig {
  DepthResolution resolution = DepthResolution::kNetwork;
  ConfidenceThreshold threshold_mode = ConfidenceThreshold::kPercentile;
  double confidence_threshold = 10.0;  // absolute conf, or percentile in [0, 100) per frame
  bool use_consistency = true;         // consistency enters the mask
  geometry::DepthConsistencyConfig consistency;
  bool mask_depth = true;  // write NaN into depth where the mask is 0
  bool keep_rgb = true;

  std::string validate() const;
};

// FrameOutputBuilder's buffers for the confidence percentile, reused from frame to frame.
struct FrameOutputSample {
  std::vector<float> values;  // the sampled confidences
  geometry::SelectBuffers<float> select;
};

// Turns one frame of an aligned window into a FrameOutput: global pose and depth in output
// units, intrinsics at network and original resolution, confidence, masks. Not thread-safe: it
// caches the resampling tables (one preprocessing is shared by a whole stream) and reuses the
// images of outputs that every consumer has released (a consumer that still holds an output
// keeps it to itself: it is never written again).
class FrameOutputBuilder {
 public:
  using Config = FrameOutputConfig;
  explicit FrameOutputBuilder(const Config& config);

  // T_W_C: the frame's pose in chain units; depth_scale: chain units per window unit (the
  // window's Sim(3) scale). Output units = chain units * scale.scale. camera_estimated: set when
  // the prediction was re-expressed for a calibration (applyCalibration()): the network's own
  // camera, reported as FrameOutput::camera_estimated / focal_error.
  FrameOutput build(const Frame& frame, const engine::FramePrediction& prediction,
                    const Eigen::Isometry3d& T_W_C, double depth_scale, const ScaleEstimate& scale,
                    const std::optional<geometry::PinholeCamera>& camera_estimated = {}) const;

 private:
  struct RemapTable {
    std::array<double, 12> key{};
    cv::Mat map_x, map_y;
    cv::Mat fixed_xy, fixed_a;  // map_x/map_y in cv::convertMaps' fixed point (bilinear remap)
    // Nearest neighbour is separable: output column u reads source column col[u], output row v
    // source row row[v]; -1 = outside the source (border value). As cv::remap rounds map_x/y.
    std::vector<int> col, row;
    // The bilinear remap of fixed_xy/fixed_a for a CV_8UC3 source, read per row and column.
    std::shared_ptr<const internal::SeparableBilinearRemap> bilinear;
  };
  // Tables mapping output pixels to source pixels, rebuilt when the key changes.
  const RemapTable& table(RemapTable& cache, const std::array<double, 12>& key, int width,
                          int height, bool to_network) const;

  // An image of this shape: a pooled one that every consumer has released, else a new one
  // (pooled while the pool stays within its byte budget). Rewriting a released output instead
  // of a fresh allocation saves its page faults (~200 for a 518x392 float map, ~10 us each on
  // this VM).
  cv::Mat acquire(int rows, int cols, int type) const;

  const Config config_;
  mutable std::vector<cv::Mat> pool_;
  mutable FrameOutputSample sample_;
  mutable RemapTable to_network_;   // network pixel -> source image pixel (rgb)
  mutable RemapTable to_original_;  // original pixel -> network pixel (depth, masks)
};

// Network-pixel camera -> the camera of the source image (undoes resize and crop/pad).
geometry::PinholeCamera originalCamera(const geometry::PinholeCamera& network,
                                       const engine::PreprocessInfo& preprocess);

}  // namespace carve::stream
