// OctomapNodelet: fuses CarveNodelet's organised clouds into an OctoMap and publishes it the way
// octomap_server does (same topic and parameter names), throttled and only on change, with a
// map that can be rebuilt when poses change (the core's OctomapMapper keeps the keyframes).
// Clouds wait for TF at their stamp (TfWaiter, ~tf_timeout_s) and are integrated by one WorkerQueue
// thread; resets (its own ~reset, CarveNodelet's Window.map_reset) and pruning go through the same
// queue, so they happen in order with the clouds around them. The worker holds each cloud until
// ~integration_delay_s after CarveNodelet's `window` message of its window (IntegrationGate, at
// most ~integration_hold_s), so integration does not take the cores from the window's output
// burst while its clouds are still being built and sent; the queue keeps them in order meanwhile
// and a full queue ends the hold (no cloud is dropped for it).
// Global corrections (CarveNodelet's MapCorrection: a loop closure, a re-levelling) re-pose the
// keyframes already in the map: the worker keeps each inserted cloud's stamp -> keyframe id
// (KeyframeStampIndex, bounded by the mapper's store), the correction is checked in the callback,
// waits for TF when its frame is not ~frame_id, and is queued in order with the clouds (never
// dropped for space); the worker hands the poses to OctomapMapper::updatePoses, whose background
// rebuild swaps the map in (the publisher then re-renders everything: the swap reports `full`).
// Poses of keyframes whose clouds have not arrived yet (still waiting for TF) are held and used
// when those clouds are inserted; stamps older than the map's newest keyframe and not in it (a
// nodelet started late, keyframes dropped from the store) are counted and ignored.

#include <atomic>
#include <chrono>
#include <future>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <diagnostic_updater/diagnostic_updater.h>
#include <nodelet/nodelet.h>
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_srvs/Empty.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>
#include <pluginlib/class_list_macros.hpp>

#include "carve_ros/BoundingBoxQuery.h"
#include "carve_ros/MapCorrection.h"
#include "carve_ros/SaveMap.h"
#include "carve_ros/Window.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/worker_queue.h"
#include "carve_ros/core/mapping/keyframe_pose_correction.h"
#include "carve_ros/core/mapping/keyframe_stamp_index.h"
#include "carve_ros/ros/conversions.h"
#include "carve_ros/ros/integration_gate.h"
#include "carve_ros/ros/map_conversions.h"
#include "carve_ros/ros/map_publisher.h"
#include "carve_ros/ros/octomap_params.h"
#include "carve_ros/ros/ros_log_sink.h"
#include "carve_ros/ros/tf_waiter.h"
#include "carve_ros/ros/topics.h"

namespace carve_ros {
namespace {
constexpr double kServiceWaitS = 5.0;
constexpr std::uint32_t kCorrectionQueue = 8;
constexpr std::size_t kTfQueue = 16;  // clouds and corrections waiting for TF

std::string withoutSlash(const std::string& frame) {
  return !frame.empty() && frame[0] == '/' ? frame.substr(1) : frame;
}

// MapCorrection -> core correction in the message's frame, checked field by field (throws
// carve::Error naming the field).
carve::mapping::KeyframePoseCorrection toCorrection(const MapCorrection& msg) {
  if (withoutSlash(msg.header.frame_id).empty())
    throw carve::Error("header.frame_id is empty, expected the map frame of the poses");
  std::vector<std::int64_t> stamps_ns;
  stamps_ns.reserve(msg.keyframe_stamps.size());
  for (const ros::Time& stamp : msg.keyframe_stamps)
    stamps_ns.push_back(static_cast<std::int64_t>(stamp.toNSec()));
  std::vector<carve::mapping::PoseFields> poses(msg.poses.size());
  for (std::size_t i = 0; i < msg.poses.size(); ++i) {
    const auto& p = msg.poses[i];
    poses[i].position = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
    poses[i].orientation_xyzw =
        Eigen::Vector4d(p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w);
  }
  return carve::mapping::KeyframePoseCorrection::fromFields(stamps_ns, poses);
}

std::string describe(const MapCorrection& msg) {
  std::ostringstream out;
  out << (msg.kind.empty() ? "correction" : msg.kind) << " of segment " << msg.segment << " ("
      << msg.keyframe_stamps.size() << " keyframes, up to " << msg.correction_m << " m / "
      << msg.correction_deg << " deg)";
  return out.str();
}
}  // namespace

class OctomapNodelet : public nodelet::Nodelet {
 public:
  ~OctomapNodelet() override { shutdown(); }

 private:
  struct Job {
    enum class Kind { kCloud, kReset, kPrune, kCorrection } kind = Kind::kCloud;
    carve::PointCloud cloud_C;
    Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
    std::int64_t stamp_ns = 0;                          // kCloud: the cloud's header stamp
    IntegrationGate::Clock::time_point ready_at;        // kCloud: when its transform was there
    carve::mapping::KeyframePoseCorrection correction;  // kCorrection: poses in ~frame_id
    std::string reason;                                 // kReset; kCorrection: what it is
    std::shared_ptr<std::promise<void>> done;           // kReset from the service
  };

  void onInit() override;
  void cloudCallback(const sensor_msgs::PointCloud2ConstPtr& cloud);
  void windowCallback(const carve_ros::WindowConstPtr& window);
  void onMapReset(const carve_ros::Window& window);
  void correctionCallback(const carve_ros::MapCorrectionConstPtr& msg);
  void queueCorrection(const carve_ros::MapCorrection& msg, const Eigen::Isometry3d& T_W_M);
  void applyCorrection(const Job& job);
  void rejectCorrection(const std::string& what);
  void handle(Job& job);
  std::shared_future<void> queueReset(const std::string& reason);
  void publishMap();
  bool resetService(std_srvs::Empty::Request&, std_srvs::Empty::Response&);
  bool clearBbxService(BoundingBoxQuery::Request& request, BoundingBoxQuery::Response&);
  bool saveMapService(SaveMap::Request& request, SaveMap::Response& response);
  void produceDiagnostics(diagnostic_updater::DiagnosticStatusWrapper& status);
  void noteProblem(const std::string& what, bool rejected_cloud);
  void shutdown();

  OctomapNodeletConfig config_;
  std::string config_error_;
  std::unique_ptr<RosLogSinkHandle> log_sink_;
  std::unique_ptr<carve::mapping::OctomapMapper> mapper_;

  std::shared_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  ros::Subscriber cloud_sub_, window_sub_, correction_sub_;
  // Clouds, and corrections in another frame than ~frame_id, wait here for TF at their stamp.
  std::unique_ptr<TfWaiter> tf_waiter_;
  std::unique_ptr<MapPublisher> map_publisher_;
  ros::ServiceServer reset_srv_, clear_srv_, save_srv_;
  ros::WallTimer publish_timer_, diagnostics_timer_,
      prune_timer_;  // wall time: a paused bag clock must not stop them
  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;
  std::unique_ptr<IntegrationGate> gate_;  // the worker holds each cloud until its window is out
  std::unique_ptr<carve::WorkerQueue<Job>> worker_;
  std::atomic<bool> shut_down_{false};

  std::int64_t next_id_ = 0;  // worker only: keyframe ids never collide across bag loops
  carve::mapping::KeyframeStampIndex stamps_;  // worker only: the stored keyframes by stamp
  std::optional<std::uint32_t> last_segment_;  // window callback only

  std::mutex stats_mutex_;
  std::uint64_t clouds_in_ = 0, clouds_inserted_ = 0, clouds_rejected_ = 0, resets_ = 0;
  std::uint64_t errors_ = 0;
  std::uint64_t clouds_held_ = 0, holds_timed_out_ = 0, holds_flushed_ = 0;
  double last_hold_ms_ = 0.0;
  std::uint64_t corrections_applied_ = 0, corrections_rejected_ = 0, keyframes_reposed_ = 0;
  std::uint64_t correction_stamps_ignored_ = 0, keyframes_corrected_on_arrival_ = 0;
  std::string last_correction_;
  double last_insert_ms_ = 0.0, last_publish_ms_ = 0.0, last_publish_lock_ms_ = 0.0;
  std::string last_problem_, last_reset_;
};

void OctomapNodelet::onInit() {
  ros::NodeHandle& nh = getNodeHandle();
  ros::NodeHandle& pnh = getPrivateNodeHandle();
  log_sink_ = std::make_unique<RosLogSinkHandle>();
  ScopedLogName log_name(getName());
  config_ = loadOctomapNodeletConfig(pnh, &config_error_);
  for (const auto& key : unknownParams(pnh, octomapNodeletParams()))
    NODELET_WARN("unknown parameter ~%s (ignored; config/octomap.yaml lists the valid ones)",
                 key.c_str());
  if (config_error_.empty()) config_error_ = validate(config_);
  if (config_error_.empty()) {
    try {
      mapper_ = std::make_unique<carve::mapping::OctomapMapper>(config_.mapper);
    } catch (const std::exception& e) {
      config_error_ = e.what();
    }
  }

  diagnostics_ = std::make_unique<diagnostic_updater::Updater>(nh, pnh, getName());
  diagnostics_->setHardwareID("carve");
  diagnostics_->add("octomap", this, &OctomapNodelet::produceDiagnostics);
  diagnostics_timer_ =
      nh.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) {
        try {
          diagnostics_->force_update();
        } catch (const std::exception& e) {
          noteProblem(std::string("diagnostics: ") + e.what(), false);
        }
      });
  if (!config_error_.empty()) {
    NODELET_ERROR("not running: %s", config_error_.c_str());
    return;
  }

  map_publisher_ = std::make_unique<MapPublisher>(nh, config_);

  carve::WorkerQueue<Job>::Options queue;
  queue.name = getName() + " worker";
  queue.capacity = static_cast<std::size_t>(config_.queue_size);
  queue.nice = config_.worker_nice;  // its ray-casting threads inherit it
  gate_ =
      std::make_unique<IntegrationGate>(config_.integration_hold_s, config_.integration_delay_s);
  worker_ = std::make_unique<carve::WorkerQueue<Job>>(
      queue, [this](Job& job) { handle(job); },
      [this](const std::string& what) { noteProblem(what, true); });

  reset_srv_ = pnh.advertiseService("reset", &OctomapNodelet::resetService, this);
  clear_srv_ = pnh.advertiseService("clear_bbx", &OctomapNodelet::clearBbxService, this);
  save_srv_ = pnh.advertiseService("save_map", &OctomapNodelet::saveMapService, this);

  tf_buffer_ = std::make_shared<tf2_ros::Buffer>(ros::Duration(30.0));
  tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_);
  tf_waiter_ = std::make_unique<TfWaiter>(nh, tf_buffer_, config_.tf_timeout_s, kTfQueue);
  // As deep as the integration queue: a burst waits there, where a drop is counted, not in
  // roscpp's queue, which drops silently.
  cloud_sub_ = nh.subscribe("points", static_cast<std::uint32_t>(config_.queue_size),
                            &OctomapNodelet::cloudCallback, this);
  window_sub_ = nh.subscribe(topics::kWindow, 8, &OctomapNodelet::windowCallback, this);
  correction_sub_ = nh.subscribe(topics::kMapCorrection, kCorrectionQueue,
                                 &OctomapNodelet::correctionCallback, this);
  publish_timer_ = nh.createWallTimer(ros::WallDuration(config_.publish_period_s),
                                      [this](const ros::WallTimerEvent&) { publishMap(); });
  if (config_.prune_period_s > 0) {
    prune_timer_ = nh.createWallTimer(ros::WallDuration(config_.prune_period_s),
                                      [this](const ros::WallTimerEvent&) {
                                        Job job;
                                        job.kind = Job::Kind::kPrune;
                                        worker_->push(std::move(job), /*keep=*/true);
                                      });
  }
  NODELET_INFO(
      "OctomapNodelet: %.3f m voxels in %s, clouds from %s, resets from %s (%s), corrections "
      "from %s",
      config_.mapper.integrator.resolution_m, config_.frame_id.c_str(),
      cloud_sub_.getTopic().c_str(), window_sub_.getTopic().c_str(),
      config_.on_reset == OnReset::kClear ? "clear" : "keep", correction_sub_.getTopic().c_str());
}

void OctomapNodelet::cloudCallback(const sensor_msgs::PointCloud2ConstPtr& cloud) {
  ScopedLogName log_name(getName());
  if (shut_down_) return;
  // Checked and converted first: a malformed cloud is rejected naming its field, not its TF.
  auto job = std::make_shared<Job>();
  try {
    job->cloud_C = fromOrganisedCloud(*cloud, config_.point_stride);
    job->stamp_ns = static_cast<std::int64_t>(cloud->header.stamp.toNSec());
  } catch (const std::exception& e) {
    noteProblem(cloud_sub_.getTopic() + ": " + e.what(), true);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++clouds_in_;
  }
  TfWaiter::Request request;
  request.target = config_.frame_id;
  request.source = cloud->header.frame_id;
  request.stamp = cloud->header.stamp;
  request.ready = [this, job](const geometry_msgs::TransformStamped& T_W_C) {
    job->T_W_C = fromTransform(T_W_C.transform);
    job->ready_at = IntegrationGate::Clock::now();
    gate_->cloudReady(job->stamp_ns);
    // Holding must never cost a cloud: with the queue about full, the held one goes now.
    if (worker_->size() + 1 >= static_cast<std::size_t>(config_.queue_size)) gate_->flush();
    worker_->push(std::move(*job));
  };
  request.missing = [this](const std::string& why) {
    noteProblem(cloud_sub_.getTopic() + ": " + why, true);
  };
  tf_waiter_->wait(std::move(request));
}

void OctomapNodelet::windowCallback(const carve_ros::WindowConstPtr& window) {
  ScopedLogName log_name(getName());
  if (shut_down_) return;
  try {
    if (window->map_reset) onMapReset(*window);  // first: it releases the old map's held cloud
    if (!window->frame_stamps.empty()) {
      gate_->windowOut(static_cast<std::int64_t>(window->frame_stamps.back().toNSec()),
                       window->map_reset);
    }
  } catch (const std::exception& e) {
    noteProblem(std::string("window callback: ") + e.what(), false);
  }
}

void OctomapNodelet::onMapReset(const carve_ros::Window& window) {
  // The first map frame we hear of needs no clearing; a later one does (once per segment).
  const bool first = !last_segment_.has_value();
  if (!first && *last_segment_ == window.segment) return;
  last_segment_ = window.segment;
  if (first || config_.on_reset == OnReset::kKeep) return;
  const std::string reason = "CarveNodelet started segment " + std::to_string(window.segment) +
                             " (" + window.segment_reason + ")";
  NODELET_WARN("%s: clearing the map (~on_reset clear)", reason.c_str());
  queueReset(reason);
}

void OctomapNodelet::correctionCallback(const carve_ros::MapCorrectionConstPtr& msg) {
  ScopedLogName log_name(getName());
  if (shut_down_) return;
  try {
    toCorrection(*msg);  // rejects a malformed message here, naming the field
    if (withoutSlash(msg->header.frame_id) == config_.frame_id) {
      queueCorrection(*msg, Eigen::Isometry3d::Identity());
    } else {
      TfWaiter::Request request;
      request.target = config_.frame_id;
      request.source = msg->header.frame_id;
      request.stamp = msg->header.stamp;
      request.ready = [this, msg](const geometry_msgs::TransformStamped& T_W_M) {
        queueCorrection(*msg, fromTransform(T_W_M.transform));
      };
      request.missing = [this](const std::string& why) {
        rejectCorrection(correction_sub_.getTopic() + ": " + why);
      };
      tf_waiter_->wait(std::move(request));
    }
  } catch (const std::exception& e) {
    rejectCorrection(correction_sub_.getTopic() + ": " + e.what());
  } catch (...) {
    rejectCorrection(correction_sub_.getTopic() + ": unknown exception");
  }
}

void OctomapNodelet::queueCorrection(const carve_ros::MapCorrection& msg,
                                     const Eigen::Isometry3d& T_W_M) {
  Job job;
  job.kind = Job::Kind::kCorrection;
  job.correction = toCorrection(msg).transformed(T_W_M);
  job.reason = describe(msg);
  // Kept: never dropped for space, and behind the clouds it may re-pose.
  worker_->push(std::move(job), /*keep=*/true);
}

void OctomapNodelet::applyCorrection(const Job& job) {
  const auto resolved = stamps_.resolve(job.correction);
  // The index holds only stored keyframes, so the mapper ignores none (counted if it did).
  const std::size_t ignored =
      resolved.T_W_C_by_id.empty() ? 0 : mapper_->updatePoses(resolved.T_W_C_by_id);
  const std::size_t moved = resolved.T_W_C_by_id.size() - ignored;
  const std::size_t held = stamps_.holdLatePoses(job.correction);
  const std::size_t not_in_map = resolved.unknown - held + ignored;
  const std::string summary = job.reason + ": " + std::to_string(moved) + " keyframes re-posed, " +
                              std::to_string(held) + " held for clouds still to come, " +
                              std::to_string(not_in_map) + " stamps not in the map";
  NODELET_INFO("%s", summary.c_str());
  std::lock_guard<std::mutex> lock(stats_mutex_);
  ++corrections_applied_;
  keyframes_reposed_ += moved;
  correction_stamps_ignored_ += not_in_map;
  last_correction_ = summary;
}

void OctomapNodelet::rejectCorrection(const std::string& what) {
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++corrections_rejected_;
    last_problem_ = what;
  }
  NODELET_WARN_THROTTLE(5.0, "correction rejected: %s", what.c_str());
}

std::shared_future<void> OctomapNodelet::queueReset(const std::string& reason) {
  Job job;
  job.kind = Job::Kind::kReset;
  job.reason = reason;
  job.done = std::make_shared<std::promise<void>>();
  std::shared_future<void> done = job.done->get_future().share();
  worker_->clear();  // clouds of the old map that have not been integrated yet
  gate_->flush();    // and the one the worker holds: integrated at once, then cleared
  worker_->push(std::move(job), /*keep=*/true);
  return done;
}

void OctomapNodelet::handle(Job& job) {
  ScopedLogName log_name(getName());
  switch (job.kind) {
    case Job::Kind::kReset: {
      mapper_->reset();
      stamps_.clear();
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++resets_;
      last_reset_ = job.reason;
      job.done->set_value();
      return;
    }
    case Job::Kind::kPrune:
      mapper_->prune();
      return;
    case Job::Kind::kCorrection:
      applyCorrection(job);
      return;
    case Job::Kind::kCloud:
      break;
  }
  const IntegrationGate::Release release = gate_->wait(job.stamp_ns, job.ready_at);
  if (release == IntegrationGate::Release::kShutdown) return;
  if (release != IntegrationGate::Release::kNotHeld) {
    const double held_ms =
        std::chrono::duration<double, std::milli>(IntegrationGate::Clock::now() - job.ready_at)
            .count();
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++clouds_held_;
    if (release == IntegrationGate::Release::kTimeout) ++holds_timed_out_;
    if (release == IntegrationGate::Release::kFlushed) ++holds_flushed_;
    last_hold_ms_ = held_ms;
  }
  const ros::WallTime start = ros::WallTime::now();
  const auto late_pose = stamps_.takeLatePose(job.stamp_ns);  // a correction came before it
  if (late_pose) job.T_W_C = *late_pose;
  const carve::mapping::KeyframeId id = next_id_++;
  mapper_->insertKeyframe(id, job.cloud_C, job.T_W_C);
  // Bounded by the store, which drops its oldest keyframes first (KeyframeStampIndex).
  stamps_.add(job.stamp_ns, id);
  stamps_.keepNewest(mapper_->numKeyframes());
  std::lock_guard<std::mutex> lock(stats_mutex_);
  ++clouds_inserted_;
  if (late_pose) ++keyframes_corrected_on_arrival_;
  last_insert_ms_ = (ros::WallTime::now() - start).toSec() * 1e3;
}

void OctomapNodelet::publishMap() {
  ScopedLogName log_name(getName());
  const ros::WallTime start = ros::WallTime::now();
  bool rendered = false;
  double longest_lock_ms = 0.0;
  try {
    // The publisher takes the mapper's changes and renders only what changed, in short map
    // locks: insertion goes on meanwhile.
    std_msgs::Header header;
    header.stamp = ros::Time::now();
    header.frame_id = config_.frame_id;
    const auto update = map_publisher_->publish(*mapper_, header);
    rendered = update.rendered;
    longest_lock_ms = update.longest_slice_s * 1e3;
  } catch (const std::exception& e) {
    // A rendering problem must not take the manager (and the map) down.
    noteProblem(std::string("publishing the map: ") + e.what(), false);
  }
  if (!rendered) return;
  std::lock_guard<std::mutex> lock(stats_mutex_);
  last_publish_ms_ = (ros::WallTime::now() - start).toSec() * 1e3;
  last_publish_lock_ms_ = longest_lock_ms;
}

bool OctomapNodelet::resetService(std_srvs::Empty::Request&, std_srvs::Empty::Response&) {
  if (!mapper_) return false;
  const auto done = queueReset("~reset service");
  // Answer once the map is empty, so a client's next look sees it so.
  if (done.wait_for(std::chrono::duration<double>(kServiceWaitS)) != std::future_status::ready) {
    NODELET_WARN("~reset: the worker did not reach the reset within %.0f s (it will)",
                 kServiceWaitS);
    return false;
  }
  NODELET_INFO("map reset");
  return true;
}

bool OctomapNodelet::clearBbxService(BoundingBoxQuery::Request& request,
                                     BoundingBoxQuery::Response&) {
  if (!mapper_) return false;
  try {
    mapper_->clearBoundingBox(Eigen::Vector3d(request.min.x, request.min.y, request.min.z),
                              Eigen::Vector3d(request.max.x, request.max.y, request.max.z));
    return true;
  } catch (const std::exception& e) {
    // The client sees the call fail; the reason goes to the log and diagnostics.
    noteProblem(std::string("~clear_bbx: ") + e.what(), false);
    NODELET_WARN("~clear_bbx refused: %s", e.what());
    return false;
  }
}

bool OctomapNodelet::saveMapService(SaveMap::Request& request, SaveMap::Response& response) {
  const std::string path = request.path.empty() ? config_.save_path : request.path;
  try {
    if (!mapper_) throw std::runtime_error("the map is not running: " + config_error_);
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

void OctomapNodelet::noteProblem(const std::string& what, bool rejected_cloud) {
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    if (rejected_cloud)
      ++clouds_rejected_;
    else
      ++errors_;
    last_problem_ = what;
  }
  NODELET_WARN_THROTTLE(5.0, "%s", what.c_str());
}

void OctomapNodelet::produceDiagnostics(diagnostic_updater::DiagnosticStatusWrapper& status) {
  if (!config_error_.empty()) {
    status.summary(diagnostic_msgs::DiagnosticStatus::ERROR, config_error_);
    return;
  }
  // The publisher's cached counts: no walk of the tree under the lock insertion needs.
  const auto stats = map_publisher_->stats().value_or(carve::mapping::MapStats{});
  const auto lock_wait = mapper_->lockWaitStats();
  const std::uint64_t dropped = worker_->dropped();
  std::lock_guard<std::mutex> lock(stats_mutex_);
  status.add("clouds received", clouds_in_);
  status.add("waiting for TF (clouds, corrections)", tf_waiter_ ? tf_waiter_->numWaiting() : 0);
  status.add("clouds inserted", clouds_inserted_);
  status.add("clouds held for their window", clouds_held_);
  status.add("holds ended by ~integration_hold_s", holds_timed_out_);
  status.add("holds ended early (queue full, reset)", holds_flushed_);
  status.add("last hold (ms)", last_hold_ms_);
  status.add("clouds dropped (behind)", dropped);
  status.add("clouds rejected", clouds_rejected_);
  status.add("errors caught", errors_);
  status.add("resets", resets_);
  if (!last_reset_.empty()) status.add("last reset", last_reset_);
  status.add("known voxels", stats.known_voxels);
  status.add("occupied voxels", stats.occupied_voxels);
  status.add("map memory (MB)", stats.memory_bytes / 1e6);
  const auto store = mapper_->storeStats();
  status.add("stored keyframes", store.store.entries);
  status.add("keyframe store (MB)", store.store.bytes / 1e6);
  status.add("keyframes dropped from the store (budget)", store.store.dropped);
  status.add("last insert (ms)", last_insert_ms_);
  status.add("last publish (ms)", last_publish_ms_);
  status.add("last publish, longest map lock (ms)", last_publish_lock_ms_);
  status.add("longest insert wait for the map lock (ms)", lock_wait.max_wait_s * 1e3);
  status.add("rebuilds", mapper_->rebuildsCompleted());
  status.add("last rebuild (s)", mapper_->lastRebuildSeconds());
  status.add("rebuild running", mapper_->rebuildPending() ? "yes" : "no");
  status.add("corrections applied", corrections_applied_);
  status.add("corrections rejected", corrections_rejected_);
  status.add("keyframes re-posed", keyframes_reposed_);
  status.add("keyframes corrected on arrival", keyframes_corrected_on_arrival_);
  status.add("correction stamps ignored (not in the map)", correction_stamps_ignored_);
  if (!last_correction_.empty()) status.add("last correction", last_correction_);
  if (config_.projected_ground == carve::mapping::GroundReference::kAuto) {
    const auto ground_z = map_publisher_->groundLevel();
    status.add("projected_map ground z", ground_z ? std::to_string(*ground_z) : "not found yet");
  }
  if (!last_problem_.empty()) status.add("last problem", last_problem_);
  if (clouds_inserted_ == 0) {
    status.summary(diagnostic_msgs::DiagnosticStatus::WARN,
                   "no cloud integrated yet from " + cloud_sub_.getTopic());
  } else {
    status.summary(diagnostic_msgs::DiagnosticStatus::OK, "mapping");
  }
}

void OctomapNodelet::shutdown() {
  // Inputs and timers first (no new work), then the worker; the mapper stops its own rebuild.
  if (shut_down_.exchange(true)) return;
  publish_timer_.stop();
  diagnostics_timer_.stop();
  prune_timer_.stop();
  window_sub_.shutdown();
  correction_sub_.shutdown();
  cloud_sub_.shutdown();
  if (tf_waiter_) tf_waiter_->shutdown();
  if (gate_) gate_->shutdown();  // the worker may be holding a cloud
  reset_srv_.shutdown();
  clear_srv_.shutdown();
  save_srv_.shutdown();
  if (worker_) worker_->stop();
}

}  // namespace carve_ros

PLUGINLIB_EXPORT_CLASS(carve_ros::OctomapNodelet, nodelet::Nodelet)
