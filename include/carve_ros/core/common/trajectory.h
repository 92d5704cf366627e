#pragma once

#include <vector>

#include <Eigen/Geometry>

namespace carve {

// One pose of a trajectory: camera-to-world at a time stamp (seconds, as in TUM files).
struct StampedPose {
  double stamp_s = 0.0;
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
};

// The one trajectory type of the core: stamped poses in time order. Files: eval/tum_trajectory.h;
// the streaming pipeline keeps its poses by keyframe (stream::KeyframePoseStore) and exports this.
using Trajectory = std::vector<StampedPose>;

}  // namespace carve
