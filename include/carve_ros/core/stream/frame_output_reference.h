#pragma once

#include <opencv2/core.hpp>

#include "carve_ros/core/common/frame.h"
#include "carve_ros/core/engine/window_prediction.h"
#include "carve_ros/core/stream/frame_output_builder.h"

namespace carve::stream {

// One network-resolution output computed the straightforward way, one concern per pass, from the
// documented rules (the confidence threshold over the valid pixels with even u and v, the
// depth/point-map consistency, the mask, the scaled depth, the colour remapped by cv::remap):
// what FrameOutputBuilder's fused passes must reproduce byte for byte. The tests hold the builder
// to it; `bench stream` times it as the outputs stage's baseline.
struct ReferenceFrameOutput {
  cv::Mat depth, mask, consistency, rgb;
  double threshold = 0.0, mean_confidence = 0.0, consistent_fraction = 0.0;
};

// `to_output`: the factor from the prediction's depth to the published one (scale * the
// network-to-chain factor, as the builder is given).
ReferenceFrameOutput referenceFrameOutput(const Frame& frame, const engine::FramePrediction& p,
                                          const FrameOutputConfig& config, float to_output);

// Same size, type and bytes (padding between rows ignored).
bool sameBytes(const cv::Mat& a, const cv::Mat& b);

}  // namespace carve::stream
