#include "carve_ros/ros/map_publisher.h"

#include <nav_msgs/OccupancyGrid.h>
#include <sensor_msgs/PointCloud2.h>
#include <visualization_msgs/MarkerArray.h>

#include "carve_ros/core/mapping/ground_level.h"
#include "carve_ros/core/mapping/map_serialization.h"
#include "carve_ros/core/mapping/occupied_voxels.h"
#include "carve_ros/ros/map_conversions.h"

namespace carve_ros {

MapPublisher::MapPublisher(ros::NodeHandle& nh, const OctomapNodeletConfig& config)
    : config_(config) {
  binary_pub_ = nh.advertise<OctomapMsg>("octomap_binary", 1, config_.latch);
  full_pub_ = nh.advertise<OctomapMsg>("octomap_full", 1, config_.latch);
  markers_pub_ =
      nh.advertise<visualization_msgs::MarkerArray>("occupied_cells_vis_array", 1, config_.latch);
  centers_pub_ =
      nh.advertise<sensor_msgs::PointCloud2>("octomap_point_cloud_centers", 1, config_.latch);
  grid_pub_ = nh.advertise<nav_msgs::OccupancyGrid>("projected_map", 1, config_.latch);
}

std::optional<double> MapPublisher::groundLevel() const {
  std::lock_guard<std::mutex> lock(ground_mutex_);
  return ground_z_;
}

void MapPublisher::publish(const carve::mapping::OctomapMapper& mapper,
                           const carve::mapping::MapChanges& changes,
                           const std_msgs::Header& header) {
  if (changes.full) {
    grid_ = carve::mapping::OccupancyGrid2D();  // a reset or rebuild: project everything anew
    grid_ground_z_.reset();
  }
  mapper.withMap([&](const carve::mapping::OctomapIntegrator& map) {
    const auto& tree = map.tree();
    if (binary_pub_.getNumSubscribers() > 0 || config_.latch)
      binary_pub_.publish(toOctomapMsg(carve::mapping::serializeBinary(tree), header));
    if (full_pub_.getNumSubscribers() > 0 || config_.latch)
      full_pub_.publish(toOctomapMsg(carve::mapping::serializeFull(tree), header));
    if (markers_pub_.getNumSubscribers() > 0 || centers_pub_.getNumSubscribers() > 0 ||
        config_.latch) {
      carve::mapping::OccupiedVoxelsOptions options;
      options.min_z_m = config_.projection.occupancy_min_z_m;
      options.max_z_m = config_.projection.occupancy_max_z_m;
      const auto voxels = carve::mapping::collectOccupiedVoxels(tree, options);
      markers_pub_.publish(toMarkerArray(voxels, header));
      centers_pub_.publish(toCentersCloud(voxels, header));
    }
    if (grid_pub_.getNumSubscribers() > 0 || config_.latch) {
      carve::mapping::ProjectionConfig projection = config_.projection;
      projection.ground_z_m = findGround(tree);
      // A new ground level moves the height band: every column must be projected again.
      if (grid_.empty() || projection.ground_z_m != grid_ground_z_) {
        grid_ = carve::mapping::projectMap(tree, projection);
      } else {
        carve::mapping::updateProjectedMap(tree, projection, changes, &grid_);
      }
      grid_ground_z_ = projection.ground_z_m;
      grid_pub_.publish(toOccupancyGrid(grid_, header));
    }
  });
}

std::optional<double> MapPublisher::findGround(const octomap::AbstractOccupancyOcTree& tree) {
  using carve::mapping::GroundReference;
  if (config_.projected_ground == GroundReference::kNone) return std::nullopt;
  if (config_.projected_ground == GroundReference::kZero) return 0.0;
  const auto ground = carve::mapping::estimateGroundLevel(tree);
  std::lock_guard<std::mutex> lock(ground_mutex_);
  ground_z_ = ground;
  return ground;
}

}  // namespace carve_ros
