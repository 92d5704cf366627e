#pragma once

#include <cstddef>
#include <string>

#include <octomap/AbstractOccupancyOcTree.h>

namespace carve::mapping {

// Voxel-by-voxel comparison of two maps of the same resolution, at the finest level (pruned
// leaves expanded). The denominator is the union of voxels known (free or occupied) in either
// map; a voxel agrees when both know it and both call it occupied or both free.
struct MapAgreement {
  std::size_t known_union = 0;
  std::size_t agree = 0;
  std::size_t state_differs = 0;  // known in both, occupied in one and free in the other
  std::size_t only_a = 0;         // known in a, unknown in b
  std::size_t only_b = 0;
  std::size_t occupied_a = 0;
  std::size_t occupied_b = 0;
  std::size_t occupied_agree = 0;  // occupied in both

  double fraction() const {
    return known_union == 0 ? 1.0 : static_cast<double>(agree) / known_union;
  }
  std::string toString() const;
};

// Throws carve::Error when the resolutions differ or a tree type is unsupported.
MapAgreement compareMaps(const octomap::AbstractOccupancyOcTree& a,
                         const octomap::AbstractOccupancyOcTree& b);

}  // namespace carve::mapping
