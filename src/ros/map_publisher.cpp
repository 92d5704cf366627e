#include "carve_ros/ros/map_publisher.h"

#include <nav_msgs/OccupancyGrid.h>
#include <sensor_msgs/PointCloud2.h>
#include <visualization_msgs/MarkerArray.h>

#include "carve_ros/ros/map_conversions.h"

namespace carve_ros {

carve::mapping::IncrementalMapRenderer::Config MapPublisher::rendererConfig(
    const OctomapNodeletConfig& config) {
  carve::mapping::IncrementalMapRenderer::Config renderer;
  renderer.occupied.min_z_m = config.projection.occupancy_min_z_m;
  renderer.occupied.max_z_m = config.projection.occupancy_max_z_m;
  renderer.projection = config.projection;
  renderer.ground = config.projected_ground;
  return renderer;
}

MapPublisher::MapPublisher(ros::NodeHandle& nh, const OctomapNodeletConfig& config)
    : config_(config), renderer_(rendererConfig(config)) {
  binary_.pub = nh.advertise<OctomapMsg>("octomap_binary", 1, config_.latch);
  full_.pub = nh.advertise<OctomapMsg>("octomap_full", 1, config_.latch);
  markers_.pub =
      nh.advertise<visualization_msgs::MarkerArray>("occupied_cells_vis_array", 1, config_.latch);
  centers_.pub =
      nh.advertise<sensor_msgs::PointCloud2>("octomap_point_cloud_centers", 1, config_.latch);
  grid_.pub = nh.advertise<nav_msgs::OccupancyGrid>("projected_map", 1, config_.latch);
}

std::optional<double> MapPublisher::groundLevel() const {
  std::lock_guard<std::mutex> lock(info_mutex_);
  return ground_z_;
}

std::optional<carve::mapping::MapStats> MapPublisher::stats() const {
  std::lock_guard<std::mutex> lock(info_mutex_);
  return stats_;
}

bool MapPublisher::due(Topic* topic, std::uint64_t version) const {
  const std::uint32_t subscribers = topic->pub.getNumSubscribers();
  if (subscribers == 0 && !config_.latch) {
    topic->subscribers = 0;
    return false;
  }
  // Latched: the last message stays valid for late subscribers until the content changes.
  const bool joined = !config_.latch && subscribers > topic->subscribers;
  if (version == topic->version && !joined) return false;
  topic->version = version;
  topic->subscribers = subscribers;
  return true;
}

carve::mapping::IncrementalMapRenderer::UpdateStats MapPublisher::publish(
    carve::mapping::OctomapMapper& mapper, const std_msgs::Header& header) {
  const auto update = renderer_.update(mapper);
  const carve::mapping::MapRendering& r = renderer_.rendering();
  if (r.binary_version == 0) return update;  // nothing rendered yet
  {
    std::lock_guard<std::mutex> lock(info_mutex_);
    stats_ = r.stats;
    if (config_.projected_ground == carve::mapping::GroundReference::kAuto)
      ground_z_ = r.ground_z_m;
  }
  // Messages are built outside the map lock, from the rendering's immutable outputs.
  if (due(&binary_, r.binary_version)) binary_.pub.publish(toOctomapMsg(*r.binary, header));
  if (due(&full_, r.full_version)) full_.pub.publish(toOctomapMsg(*r.full, header));
  if (due(&markers_, r.occupied_version)) markers_.pub.publish(toMarkerArray(*r.occupied, header));
  if (due(&centers_, r.occupied_version)) centers_.pub.publish(toCentersCloud(*r.occupied, header));
  if (due(&grid_, r.grid_version)) grid_.pub.publish(toOccupancyGrid(*r.grid, header));
  return update;
}

}  // namespace carve_ros
