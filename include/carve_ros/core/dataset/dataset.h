#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "carve_ros/core/common/frame.h"

namespace carve::dataset {

// A random-access sequence of frames: an image folder, 7-Scenes, TUM RGB-D, a bag, the
// built-in scene. Readers load lazily, so a 10k-frame folder costs nothing until read.
class Dataset {
 public:
  virtual ~Dataset() = default;
  virtual std::size_t size() const = 0;
  virtual Frame frame(std::size_t index) const = 0;  // throws carve::Error on unreadable data
  virtual std::string description() const = 0;       // "7scenes:/data/redkitchen (300 frames)"
};

// Opens "kind:argument[,options]" — e.g. "7scenes:DIR", "tum:DIR", "images:DIR", "bag:FILE",
// "sim" or "sim:frames=60,width=640". Throws carve::Error listing the valid kinds.
std::unique_ptr<Dataset> openDataset(const std::string& spec);

}  // namespace carve::dataset
