#pragma once

#include <memory>
#include <string>

#include "carve_ros/core/dataset/dataset.h"

namespace carve::sim {

// The built-in synthetic scene as a dataset: options "frames=60,width=640,height=480,..."
// (empty = defaults). Throws carve::Error naming an unknown or invalid option.
std::unique_ptr<dataset::Dataset> makeSimDataset(const std::string& options);

}  // namespace carve::sim
