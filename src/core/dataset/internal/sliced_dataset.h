#pragma once

#include <memory>
#include <string>
#include <vector>

#include "carve_ros/core/dataset/dataset.h"

namespace carve::dataset::internal {

// The frames [begin, end) of another dataset, every `stride`-th one ("frames=A:B,stride=N").
// Frames keep their source index, name and stamp.
class SlicedDataset : public Dataset {
 public:
  SlicedDataset(std::unique_ptr<Dataset> source, std::size_t begin, std::size_t end,
                std::size_t stride);
  std::size_t size() const override { return indices_.size(); }
  Frame frame(std::size_t index) const override;
  std::string description() const override;

 private:
  std::unique_ptr<Dataset> source_;
  std::vector<std::size_t> indices_;
  std::string what_;
};

}  // namespace carve::dataset::internal
