#include "internal/sliced_dataset.h"

#include "carve_ros/core/common/error.h"

namespace carve::dataset::internal {

SlicedDataset::SlicedDataset(std::unique_ptr<Dataset> source, std::size_t begin, std::size_t end,
                             std::size_t stride)
    : source_(std::move(source)) {
  for (std::size_t i = begin; i < end && i < source_->size(); i += stride) indices_.push_back(i);
  what_ = "frames " + std::to_string(begin) + ":" + std::to_string(end) + " stride " +
          std::to_string(stride);
}

Frame SlicedDataset::frame(std::size_t index) const {
  if (index >= indices_.size()) {
    throw Error("dataset: frame " + std::to_string(index) + " out of range (size " +
                std::to_string(indices_.size()) + ", " + what_ + " of " + source_->description() +
                ")");
  }
  return source_->frame(indices_[index]);
}

std::string SlicedDataset::description() const {
  return source_->description() + " [" + what_ + ": " + std::to_string(indices_.size()) +
         " frames]";
}

}  // namespace carve::dataset::internal
