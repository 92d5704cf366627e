// OctomapNodelet: fuses CarveNodelet's organised clouds into an OctoMap and publishes it the way
// octomap_server does (same topic and parameter names), throttled and only on change, with a
// map that can be rebuilt when poses change (the core's OctomapMapper keeps every keyframe).

#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

#include <diagnostic_updater/diagnostic_updater.h>
#include <message_filters/subscriber.h>
#include <nav_msgs/OccupancyGrid.h>
#include <nodelet/nodelet.h>
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_srvs/Empty.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/message_filter.h>
#include <tf2_ros/transform_listener.h>
#include <visualization_msgs/MarkerArray.h>
#include <pluginlib/class_list_macros.hpp>

#include "carve_ros/BoundingBoxQuery.h"
#include "carve_ros/SaveMap.h"
#include "carve_ros/core/mapping/ground_level.h"
#include "carve_ros/core/mapping/occupied_voxels.h"
#include "carve_ros/core/mapping/projected_map.h"
#include "carve_ros/ros/conversions.h"
#include "carve_ros/ros/map_conversions.h"
#include "carve_ros/ros/octomap_params.h"

namespace carve_ros {

class OctomapNodelet : public nodelet::Nodelet {
 public:
  ~OctomapNodelet() override;

 private:
  void onInit() override;
  void cloudCallback(const sensor_msgs::PointCloud2ConstPtr& cloud);
  void workerLoop();
  void publishMap();
  void publishRenderings(const carve::mapping::MapChanges& changes, const std_msgs::Header& header);
  // projected_map's ground level under ~projected_map/ground (nullopt: none / not found yet).
  std::optional<double> groundLevel(const octomap::AbstractOccupancyOcTree& tree);
  bool resetService(std_srvs::Empty::Request&, std_srvs::Empty::Response&);
  bool clearBbxService(BoundingBoxQuery::Request& request, BoundingBoxQuery::Response&);
  bool saveMapService(SaveMap::Request& request, SaveMap::Response& response);
  void produceDiagnostics(diagnostic_updater::DiagnosticStatusWrapper& status);

  OctomapNodeletConfig config_;
  std::string config_error_;
  std::unique_ptr<carve::mapping::OctomapMapper> mapper_;
  carve::mapping::OccupancyGrid2D grid_;
  std::optional<double> grid_ground_z_;  // the ground level grid_ was projected with
  std::optional<double> ground_z_;       // the last estimate, for diagnostics (stats_mutex_)

  std::shared_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  message_filters::Subscriber<sensor_msgs::PointCloud2> cloud_sub_;
  std::unique_ptr<tf2_ros::MessageFilter<sensor_msgs::PointCloud2>> tf_filter_;
  ros::Publisher binary_pub_, full_pub_, markers_pub_, centers_pub_, grid_pub_;
  ros::ServiceServer reset_srv_, clear_srv_, save_srv_;
  ros::WallTimer publish_timer_,
      diagnostics_timer_;  // wall time: a paused bag clock must not stop them
  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;

  struct Pending {
    carve::mapping::PointCloud cloud_C;
    Eigen::Isometry3d T_W_C;
    std::int64_t id = 0;
  };
  std::mutex queue_mutex_;
  std::condition_variable queue_cv_;
  std::deque<Pending> queue_;
  bool stop_ = false;
  std::thread worker_;

  std::mutex stats_mutex_;
  std::uint64_t clouds_in_ = 0, clouds_inserted_ = 0, clouds_dropped_ = 0, clouds_rejected_ = 0;
  double last_insert_ms_ = 0.0, last_publish_ms_ = 0.0;
  std::string last_problem_;
};

OctomapNodelet::~OctomapNodelet() {
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    stop_ = true;
  }
  queue_cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

void OctomapNodelet::onInit() {
  ros::NodeHandle& nh = getNodeHandle();
  ros::NodeHandle& pnh = getPrivateNodeHandle();
  config_ = loadOctomapNodeletConfig(pnh, &config_error_);
  for (const auto& key : unknownParams(pnh, octomapNodeletParams()))
    NODELET_WARN("unknown parameter ~%s (ignored; config/octomap.yaml lists the valid ones)",
                 key.c_str());
  if (config_error_.empty()) config_error_ = validate(config_);

  diagnostics_ = std::make_unique<diagnostic_updater::Updater>(nh, pnh, getName());
  diagnostics_->setHardwareID("carve");
  diagnostics_->add("octomap", this, &OctomapNodelet::produceDiagnostics);
  diagnostics_timer_ = nh.createWallTimer(
      ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) { diagnostics_->force_update(); });
  if (!config_error_.empty()) {
    NODELET_ERROR("not running: %s", config_error_.c_str());
    return;
  }
  mapper_ = std::make_unique<carve::mapping::OctomapMapper>(config_.mapper);

  binary_pub_ = nh.advertise<OctomapMsg>("octomap_binary", 1, config_.latch);
  full_pub_ = nh.advertise<OctomapMsg>("octomap_full", 1, config_.latch);
  markers_pub_ =
      nh.advertise<visualization_msgs::MarkerArray>("occupied_cells_vis_array", 1, config_.latch);
  centers_pub_ =
      nh.advertise<sensor_msgs::PointCloud2>("octomap_point_cloud_centers", 1, config_.latch);
  grid_pub_ = nh.advertise<nav_msgs::OccupancyGrid>("projected_map", 1, config_.latch);
  reset_srv_ = pnh.advertiseService("reset", &OctomapNodelet::resetService, this);
  clear_srv_ = pnh.advertiseService("clear_bbx", &OctomapNodelet::clearBbxService, this);
  save_srv_ = pnh.advertiseService("save_map", &OctomapNodelet::saveMapService, this);

  tf_buffer_ = std::make_shared<tf2_ros::Buffer>(ros::Duration(30.0));
  tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_);
  cloud_sub_.subscribe(nh, "points", 4);
  tf_filter_ = std::make_unique<tf2_ros::MessageFilter<sensor_msgs::PointCloud2>>(
      cloud_sub_, *tf_buffer_, config_.frame_id, 16, nh);
  tf_filter_->setTolerance(ros::Duration(config_.tf_timeout_s));
  tf_filter_->registerCallback(&OctomapNodelet::cloudCallback, this);
  worker_ = std::thread(&OctomapNodelet::workerLoop, this);
  publish_timer_ = nh.createWallTimer(ros::WallDuration(config_.publish_period_s),
                                      [this](const ros::WallTimerEvent&) { publishMap(); });
  NODELET_INFO("OctomapNodelet: %.3f m voxels in %s, clouds from %s",
               config_.mapper.integrator.resolution_m, config_.frame_id.c_str(),
               cloud_sub_.getTopic().c_str());
}

void OctomapNodelet::cloudCallback(const sensor_msgs::PointCloud2ConstPtr& cloud) {
  Pending pending;
  try {
    pending.T_W_C = fromTransform(
        tf_buffer_->lookupTransform(config_.frame_id, cloud->header.frame_id, cloud->header.stamp)
            .transform);
    pending.cloud_C = fromOrganisedCloud(*cloud, config_.point_stride);
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++clouds_rejected_;
    last_problem_ = cloud_sub_.getTopic() + ": " + e.what();
    NODELET_WARN_THROTTLE(5.0, "dropping cloud: %s", last_problem_.c_str());
    return;
  }
  pending.id = static_cast<std::int64_t>(cloud->header.stamp.toNSec());
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++clouds_in_;
  }
  std::lock_guard<std::mutex> lock(queue_mutex_);
  if (static_cast<int>(queue_.size()) >= config_.queue_size) {
    queue_.pop_front();
    std::lock_guard<std::mutex> stats_lock(stats_mutex_);
    ++clouds_dropped_;
  }
  queue_.push_back(std::move(pending));
  queue_cv_.notify_one();
}

void OctomapNodelet::workerLoop() {
  while (true) {
    Pending pending;
    {
      std::unique_lock<std::mutex> lock(queue_mutex_);
      queue_cv_.wait(lock, [this] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      pending = std::move(queue_.front());
      queue_.pop_front();
    }
    const ros::WallTime start = ros::WallTime::now();
    try {
      mapper_->insertKeyframe(pending.id, pending.cloud_C, pending.T_W_C);
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++clouds_inserted_;
      last_insert_ms_ = (ros::WallTime::now() - start).toSec() * 1e3;
    } catch (const std::exception& e) {
      // A bad cloud (a stamp seen twice, ...) never costs the map: skip it.
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++clouds_rejected_;
      last_problem_ = e.what();
      NODELET_WARN_THROTTLE(5.0, "cloud not inserted: %s", e.what());
    }
  }
}

void OctomapNodelet::publishMap() {
  const carve::mapping::MapChanges changes = mapper_->takeChanges();
  if (!changes.any()) return;
  const ros::WallTime start = ros::WallTime::now();
  std_msgs::Header header;
  header.stamp = ros::Time::now();
  header.frame_id = config_.frame_id;
  try {
    publishRenderings(changes, header);
  } catch (const std::exception& e) {
    // A rendering problem must not take the manager (and the map) down.
    std::lock_guard<std::mutex> lock(stats_mutex_);
    last_problem_ = std::string("publishing the map: ") + e.what();
    NODELET_ERROR_THROTTLE(5.0, "%s", last_problem_.c_str());
  }
  std::lock_guard<std::mutex> lock(stats_mutex_);
  last_publish_ms_ = (ros::WallTime::now() - start).toSec() * 1e3;
}

void OctomapNodelet::publishRenderings(const carve::mapping::MapChanges& changes,
                                       const std_msgs::Header& header) {
  mapper_->withMap([&](const carve::mapping::OctomapIntegrator& map) {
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
      projection.ground_z_m = groundLevel(tree);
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

std::optional<double> OctomapNodelet::groundLevel(const octomap::AbstractOccupancyOcTree& tree) {
  using carve::mapping::GroundReference;
  if (config_.projected_ground == GroundReference::kNone) return std::nullopt;
  if (config_.projected_ground == GroundReference::kZero) return 0.0;
  const auto ground = carve::mapping::estimateGroundLevel(tree);
  std::lock_guard<std::mutex> lock(stats_mutex_);
  ground_z_ = ground;
  return ground;
}

bool OctomapNodelet::resetService(std_srvs::Empty::Request&, std_srvs::Empty::Response&) {
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    queue_.clear();
  }
  mapper_->reset();
  grid_ = carve::mapping::OccupancyGrid2D();
  grid_ground_z_.reset();
  NODELET_INFO("map reset");
  return true;
}

bool OctomapNodelet::clearBbxService(BoundingBoxQuery::Request& request,
                                     BoundingBoxQuery::Response&) {
  mapper_->clearBoundingBox(Eigen::Vector3d(request.min.x, request.min.y, request.min.z),
                            Eigen::Vector3d(request.max.x, request.max.y, request.max.z));
  return true;
}

bool OctomapNodelet::saveMapService(SaveMap::Request& request, SaveMap::Response& response) {
  const std::string path = request.path.empty() ? config_.save_path : request.path;
  try {
    mapper_->save(path);
    const auto stats = mapper_->stats();
    response.success = true;
    response.message = "wrote " + path + " (" + std::to_string(stats.occupied_voxels) +
                       " occupied voxels of " + std::to_string(stats.known_voxels) + " known)";
  } catch (const std::exception& e) {
    response.success = false;
    response.message = e.what();
  }
  return true;
}

void OctomapNodelet::produceDiagnostics(diagnostic_updater::DiagnosticStatusWrapper& status) {
  if (!config_error_.empty()) {
    status.summary(diagnostic_msgs::DiagnosticStatus::ERROR, config_error_);
    return;
  }
  const auto stats = mapper_->stats();
  std::lock_guard<std::mutex> lock(stats_mutex_);
  status.add("clouds received", clouds_in_);
  status.add("clouds inserted", clouds_inserted_);
  status.add("clouds dropped (behind)", clouds_dropped_);
  status.add("clouds rejected", clouds_rejected_);
  status.add("known voxels", stats.known_voxels);
  status.add("occupied voxels", stats.occupied_voxels);
  status.add("map memory (MB)", stats.memory_bytes / 1e6);
  status.add("last insert (ms)", last_insert_ms_);
  status.add("last publish (ms)", last_publish_ms_);
  status.add("rebuilds", mapper_->rebuildsCompleted());
  if (config_.projected_ground == carve::mapping::GroundReference::kAuto) {
    status.add("projected_map ground z", ground_z_ ? std::to_string(*ground_z_) : "not found yet");
  }
  if (!last_problem_.empty()) status.add("last problem", last_problem_);
  if (clouds_inserted_ == 0) {
    status.summary(diagnostic_msgs::DiagnosticStatus::WARN,
                   "no cloud integrated yet from " + cloud_sub_.getTopic());
  } else {
    status.summary(diagnostic_msgs::DiagnosticStatus::OK, "mapping");
  }
}

}  // namespace carve_ros

PLUGINLIB_EXPORT_CLASS(carve_ros::OctomapNodelet, nodelet::Nodelet)
