#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/sim/sim_options.h"

namespace carve::sim {

// The built-in synthetic scene as a dataset: options "frames=60,width=640,height=480,..."
// (empty = defaults). Throws carve::Error naming an unknown or invalid option.
//
// Frame i is rendered on demand (deterministically) at time i / fps along the camera path;
// its stamp is kStartStamp_ns + i / fps, its name "sim/000123", and its ground truth holds
// depth_m (z-depth, NaN = nothing hit), T_W_C (optical frame to world, z up) and the camera.
std::unique_ptr<dataset::Dataset> makeSimDataset(const std::string& options);
std::unique_ptr<dataset::Dataset> makeSimDataset(const SimOptions& options);

// Stamps start at 1 s, not 0: ROS reads a zero stamp as "latest" in TF look-ups.
constexpr std::int64_t kStartStamp_ns = 1000000000;

}  // namespace carve::sim
