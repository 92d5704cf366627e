// libFuzzer harness: any bytes as a ROS bag into the ROS-free reader behind `carve offline
// bag:FILE` (BagDataset: RosbagReader's record/chunk parsing, bz2/lz4 chunks, and the Image,
// CameraInfo and TFMessage decoders), then every frame it lists (at most 16).

#include <algorithm>
#include <cstdint>
#include <string>

#include "carve_ros/core/dataset/bag_dataset.h"
#include "fuzz_support.h"

namespace {
constexpr const char* kTarget = "bag";
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  carve::fuzz::silenceCoreLog();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  carve::dataset::BagDataset::Config config;
  config.file = carve::fuzz::scratchFile(kTarget).write(data, size);
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
    const carve::dataset::BagDataset bag(config);
    const std::size_t frames = std::min<std::size_t>(bag.size(), 16);
    for (std::size_t i = 0; i < frames; ++i) {
      carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
        const carve::Frame frame = bag.frame(i);
        if (frame.rgb.type() != CV_8UC3 || frame.rgb.empty()) {
          carve::fuzz::violated(kTarget, "frame " + std::to_string(i) + " is not a CV_8UC3 image");
        }
        const auto& depth = frame.ground_truth.depth_m;
        if (!depth.empty() && depth.type() != CV_32FC1) {
          carve::fuzz::violated(kTarget, "frame " + std::to_string(i) + " depth is not CV_32FC1");
        }
      });
    }
  });
  return 0;
}
