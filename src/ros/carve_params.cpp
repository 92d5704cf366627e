#include "carve_ros/ros/carve_params.h"

#include <set>

namespace carve_ros {

using C = CarveNodeletConfig;

const std::vector<ParamEntry<C>>& carveNodeletParams() {
  static const std::vector<ParamEntry<C>> table = {
      param<std::string, C>("map_frame", [](C& c) -> auto& { return c.map_frame; },
                            "fixed frame of the map, trajectory and clouds"),
      param<std::string, C>("camera_frame", [](C& c) -> auto& { return c.camera_frame; },
                            "camera optical frame; empty = the image's frame_id"),
      param<std::string, C>("odom_frame", [](C& c) -> auto& { return c.odom_frame; },
                            "with base_frame: publish map->odom through the robot's TF tree"),
      param<std::string, C>("base_frame", [](C& c) -> auto& { return c.base_frame; },
                            "robot base frame (see odom_frame)"),
      param<bool, C>("publish_tf", [](C& c) -> auto& { return c.publish_tf; },
                     "publish the estimated camera (or map->odom) transform"),
      param<std::string, C>("engine", [](C& c) -> auto& { return c.engine; },
                            "network (weights) or groundtruth (bag depth + TF)"),
      param<std::string, C>("weights", [](C& c) -> auto& { return c.weights; },
                            "model.safetensors of VGGT-1B or CARVE"),
      param<std::string, C>("config", [](C& c) -> auto& { return c.config; },
                            "network config.json; empty = VGGT-1B"),
      param<std::string, C>("key_mapping", [](C& c) -> auto& { return c.key_mapping; },
                            "JSON key mapping for a checkpoint with other tensor names"),
      param<std::string, C>("device", [](C& c) -> auto& { return c.device; }, "cpu or cuda"),
      param<std::string, C>("dtype", [](C& c) -> auto& { return c.dtype; },
                            "backbone precision: fp32, bf16, fp16 (cuda only)"),
      param<int, C>("threads", [](C& c) -> auto& { return c.threads; },
                    "CPU threads for the engine; 0 = all cores"),
      param<int, C>("queue_size", [](C& c) -> auto& { return c.queue_size; },
                    "frames waiting for the engine; the oldest is dropped beyond"),
      param<double, C>("image_timeout_s", [](C& c) -> auto& { return c.image_timeout_s; },
                       "diagnostics warn when no image arrived for this long"),
  };
  return table;
}

CarveNodeletConfig loadCarveNodeletConfig(const ros::NodeHandle& pnh) {
  CarveNodeletConfig config;
  for (const auto& entry : carveNodeletParams()) entry.load(pnh, config);
  return config;
}

std::string validate(const CarveNodeletConfig& config) {
  static const std::set<std::string> engines = {"network", "groundtruth"};
  static const std::set<std::string> devices = {"cpu", "cuda"};
  static const std::set<std::string> dtypes = {"fp32", "bf16", "fp16"};
  if (!engines.count(config.engine))
    return "~engine is '" + config.engine + "'; valid: network, groundtruth";
  if (!devices.count(config.device))
    return "~device is '" + config.device + "'; valid: cpu, cuda";
  if (!dtypes.count(config.dtype))
    return "~dtype is '" + config.dtype + "'; valid: fp32, bf16, fp16";
  if (config.map_frame.empty() || config.map_frame[0] == '/')
    return "~map_frame '" + config.map_frame + "' must be non-empty and not start with '/'";
  if (!config.odom_frame.empty() != !config.base_frame.empty())
    return "~odom_frame and ~base_frame must be set together (got '" + config.odom_frame +
           "' and '" + config.base_frame + "')";
  if (config.queue_size < 1) return "~queue_size must be >= 1";
  if (config.engine == "network" && config.weights.empty())
    return "~weights is empty: set it to a model.safetensors (or use engine:=groundtruth)";
  return "";
}

}  // namespace carve_ros
