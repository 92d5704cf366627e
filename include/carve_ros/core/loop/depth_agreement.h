#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"
#include "carve_ros/core/geometry/sim3.h"

namespace carve::loop {

// How well two keyframes' depth maps agree under a relative pose: b's depth, carried into a's
// camera, against a's own depth there. What an image match cannot verify across a wide baseline
// (the same table seen from its other end), the engine's geometry can: were the pose wrong, or
// the two views of different places, b's surface would not land on a's.
struct DepthAgreement {
  int samples = 0;    // valid depth pixels of b sampled
  int covisible = 0;  // ... that land in front of a, inside its image, on a valid depth of a
  int agreeing = 0;   // ... whose depth there matches a's within the tolerance
  int in_front = 0;   // ... that land clearly in front of a's surface (free space violated)

  // Fractions (0 when nothing was sampled / covisible).
  double covisibleFraction() const { return samples > 0 ? double(covisible) / samples : 0.0; }
  double agreeingFraction() const { return covisible > 0 ? double(agreeing) / covisible : 0.0; }
};

struct DepthAgreementConfig {
  // |depth_b in a - depth_a| <= tolerance * depth_a agrees; below (1 - tolerance) it is in front.
  double tolerance = 0.05;
  int pixel_stride = 4;  // b's pixels sampled every stride in each direction

  // Empty when valid, else each offending field named ("tolerance must be in (0, 1), got 0; ").
  std::string validate() const;
};

// depth_a/depth_b: CV_32FC1 in each keyframe's own units (NaN or <= 0 = invalid) on the grids of
// camera_a/camera_b. S_a_b maps b's camera coordinates into a's (scale included). Throws
// carve::Error on a bad map, camera or config.
DepthAgreement measureDepthAgreement(const cv::Mat& depth_a,
                                     const geometry::PinholeCamera& camera_a,
                                     const cv::Mat& depth_b,
                                     const geometry::PinholeCamera& camera_b,
                                     const geometry::Sim3& S_a_b,
                                     const DepthAgreementConfig& config = DepthAgreementConfig{});

}  // namespace carve::loop
