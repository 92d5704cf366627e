#include "carve_ros/ros/octomap_params.h"

namespace carve_ros {

using O = OctomapNodeletConfig;

const std::vector<std::pair<std::string, OnReset>>& onResetNames() {
  static const std::vector<std::pair<std::string, OnReset>> kNames = {{"clear", OnReset::kClear},
                                                                      {"keep", OnReset::kKeep}};
  return kNames;
}

const std::vector<ParamEntry<O>>& octomapNodeletParams() {
  static const std::vector<ParamEntry<O>> table = {
      param<std::string, O>(
          "frame_id", [](O & c) -> auto& { return c.frame_id; },
          "map frame; clouds are transformed into it through TF"),
      param<double, O>(
          "resolution", [](O & c) -> auto& { return c.mapper.integrator.resolution_m; },
          "voxel edge (m)"),
      param<double, O>(
          "sensor_model/hit", [](O & c) -> auto& { return c.mapper.integrator.prob_hit; },
          "probability update of an endpoint"),
      param<double, O>(
          "sensor_model/miss", [](O & c) -> auto& { return c.mapper.integrator.prob_miss; },
          "probability update of a voxel a ray passes"),
      param<double, O>(
          "sensor_model/min", [](O & c) -> auto& { return c.mapper.integrator.clamping_min; },
          "clamping minimum"),
      param<double, O>(
          "sensor_model/max", [](O & c) -> auto& { return c.mapper.integrator.clamping_max; },
          "clamping maximum"),
      param<double, O>(
          "sensor_model/max_range", [](O & c) -> auto& { return c.mapper.integrator.max_range_m; },
          "rays are cut here (m); < 0 unlimited"),
      param<double, O>(
          "pointcloud_min_z", [](O & c) -> auto& { return c.mapper.integrator.pointcloud_min_z_m; },
          "points below (map frame) are not inserted"),
      param<double, O>(
          "pointcloud_max_z", [](O & c) -> auto& { return c.mapper.integrator.pointcloud_max_z_m; },
          "points above (map frame) are not inserted"),
      param<double, O>(
          "occupancy_min_z", [](O & c) -> auto& { return c.projection.occupancy_min_z_m; },
          "projected_map and markers only show voxels above"),
      param<double, O>(
          "occupancy_max_z", [](O & c) -> auto& { return c.projection.occupancy_max_z_m; },
          "projected_map and markers only show voxels below"),
      enumParam<carve::mapping::GroundReference, O>(
          "projected_map/ground", [](O & c) -> auto& { return c.projected_ground; },
          carve::mapping::groundReferenceNames(),
          "ground level of projected_map: auto = the lowest horizontal layer of the map, zero = "
          "map z 0, none = only occupancy_min_z / occupancy_max_z"),
      param<double, O>(
          "projected_map/min_height", [](O & c) -> auto& { return c.projection.min_height_m; },
          "projected_map only shows voxels this far above the ground (the floor is no obstacle)"),
      param<double, O>(
          "projected_map/max_height", [](O & c) -> auto& { return c.projection.max_height_m; },
          "projected_map only shows voxels below this height above the ground"),
      param<float, O>(
          "min_confidence", [](O & c) -> auto& { return c.mapper.integrator.min_confidence; },
          "points whose confidence is below are not inserted"),
      param<bool, O>(
          "color", [](O & c) -> auto& { return c.mapper.integrator.color; },
          "ColorOcTree (octomap_full carries colours)"),
      param<int, O>(
          "threads", [](O & c) -> auto& { return c.mapper.integrator.num_threads; },
          "ray-casting threads"),
      param<double, O>(
          "store_voxel_size", [](O & c) -> auto& { return c.mapper.store.voxel_size_m; },
          "keyframe clouds kept for rebuilds are decimated to this voxel (m)"),
      param<double, O>(
          "store_max_mb", [](O & c) -> auto& { return c.store_max_mb; },
          "byte budget of the stored keyframe clouds (MB, 0 = unbounded); oldest thinned, then "
          "dropped from the store (not from the map)"),
      param<bool, O>(
          "latch", [](O & c) -> auto& { return c.latch; }, "latch the map topics"),
      param<double, O>(
          "publish_period_s", [](O & c) -> auto& { return c.publish_period_s; },
          "map topics at most this often, and only when the map changed"),
      param<double, O>(
          "tf_timeout_s", [](O & c) -> auto& { return c.tf_timeout_s; },
          "how long a cloud (or a correction in another frame) waits for its transform at its "
          "stamp; dropped and counted after"),
      param<double, O>(
          "integration_hold_s", [](O & c) -> auto& { return c.integration_hold_s; },
          "a cloud waits for CarveNodelet's window message of its window (so integration does "
          "not slow the window's outputs) at most this long (s) after its transform arrived; in "
          "order, never dropped for it (a full queue ends the wait); 0 = integrate at once"),
      param<double, O>(
          "integration_delay_s", [](O & c) -> auto& { return c.integration_delay_s; },
          "a window's clouds are integrated this long (s) after its window message: other "
          "subscribers are still receiving the window's clouds"),
      param<int, O>(
          "point_stride", [](O & c) -> auto& { return c.point_stride; },
          "use every N-th pixel of the organised input cloud"),
      param<int, O>(
          "queue_size", [](O & c) -> auto& { return c.queue_size; },
          "clouds waiting for integration; the oldest is dropped beyond"),
      param<int, O>(
          "worker_nice", [](O & c) -> auto& { return c.worker_nice; },
          "nice value (0 = normal .. 19 = lowest) of the integration and rebuild threads: on a "
          "loaded machine the map yields the cores to the image path"),
      enumParam<OnReset, O>(
          "on_reset", [](O & c) -> auto& { return c.on_reset; }, onResetNames(),
          "when CarveNodelet resets its map frame (~reset, bag loop, image size change)"),
      param<double, O>(
          "prune_period_s", [](O & c) -> auto& { return c.prune_period_s; },
          "prune the octree (same voxels, less memory) this often; 0 = never"),
      param<std::string, O>(
          "save_path", [](O & c) -> auto& { return c.save_path; },
          "file ~save_map writes when its request has no path (.bt or .ot)"),
  };
  return table;
}

OctomapNodeletConfig loadOctomapNodeletConfig(const ros::NodeHandle& pnh, std::string* error) {
  OctomapNodeletConfig config;
  for (const auto& entry : octomapNodeletParams()) {
    const std::string problem = entry.load(pnh, config);
    if (!problem.empty() && error && error->empty()) *error = problem;
  }
  config.mapper.rebuild_nice = config.worker_nice;
  if (config.store_max_mb > 0) {
    config.mapper.store.max_bytes = static_cast<std::size_t>(config.store_max_mb * 1e6);
  }
  return config;
}

std::string validate(const OctomapNodeletConfig& config) {
  if (config.frame_id.empty() || config.frame_id[0] == '/')
    return "~frame_id '" + config.frame_id + "' must be non-empty and not start with '/'";
  if (!(config.publish_period_s > 0 && config.publish_period_s <= 3600))
    return "~publish_period_s must be in (0, 3600] s";
  if (!(config.tf_timeout_s > 0 && config.tf_timeout_s <= 60))
    return "~tf_timeout_s must be in (0, 60] s";
  if (!(config.store_max_mb >= 0 && config.store_max_mb <= 1e6))
    return "~store_max_mb must be in [0, 1e6] MB (0 = unbounded)";
  if (!(config.prune_period_s >= 0 && config.prune_period_s <= 1e6))
    return "~prune_period_s must be >= 0 s (0 = never)";
  if (!(config.integration_hold_s >= 0 && config.integration_hold_s <= 10))
    return "~integration_hold_s must be in [0, 10] s (0 = integrate at once)";
  if (!(config.integration_delay_s >= 0 && config.integration_delay_s <= 10))
    return "~integration_delay_s must be in [0, 10] s";
  if (config.point_stride < 1) return "~point_stride must be >= 1";
  if (config.queue_size < 1 || config.queue_size > 1000) return "~queue_size must be in [1, 1000]";
  if (config.worker_nice < 0 || config.worker_nice > 19)
    return "~worker_nice must be in [0, 19], got " + std::to_string(config.worker_nice);
  if (!(config.projection.min_height_m < config.projection.max_height_m))
    return "~projected_map/min_height must be below ~projected_map/max_height";
  const std::string mapper = config.mapper.validate();
  if (!mapper.empty()) return mapper;
  return "";
}

}  // namespace carve_ros
