// CarveNodelet: camera frames in; depth, CameraInfo, PointCloud2, pose, path, window and TF out.
// The nodelet only wires things: InputSynchronizer turns the topics into complete frames, the
// frame callback runs the keyframe gate (Pipeline::enqueue) and wakes one WorkerQueue thread
// that runs the windows (Pipeline::process), and WindowPublisher turns results into messages.
// Subscriptions are eager, unlike depth_image_proc's lazy connectCb: a mapper must keep mapping
// while nobody watches its outputs (octomap_server does the same).
// The map frame: the core's carve::loop::MapBuilder (the same one `carve offline` uses) says
// where every pose goes. After each window went out, the worker hands it to the MapBuilder:
// ~loop_closure runs loop windows through the same engine (on the worker thread), ~relevel
// re-estimates the map's up. Each accepted loop and each re-level is published as MapCorrection
// (kind "loop" / "level", every keyframe it moved) with the path republished corrected, and later
// windows are published in the corrected map frame (WindowPublisher's header says what a TF
// consumer sees). Loops closed within one window each get their message (their own statistics),
// all with the poses after the last of them. A failure there costs that window its corrections
// only: it is counted and reported, the outputs went out already.

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <future>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <diagnostic_updater/diagnostic_updater.h>
#include <nodelet/nodelet.h>
#include <ros/ros.h>
#include <std_srvs/Trigger.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>
#include <pluginlib/class_list_macros.hpp>

#include "carve_ros/MapCorrection.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/worker_queue.h"
#include "carve_ros/core/loop/map_builder.h"
#include "carve_ros/core/stream/engine_factory.h"
#include "carve_ros/core/stream/pipeline.h"
#include "carve_ros/ros/carve_params.h"
#include "carve_ros/ros/health_monitor.h"
#include "carve_ros/ros/imu_input.h"
#include "carve_ros/ros/input_synchronizer.h"
#include "carve_ros/ros/ros_log_sink.h"
#include "carve_ros/ros/window_publisher.h"

namespace carve_ros {
namespace {
constexpr double kResetWaitS = 5.0;  // ~reset answers once the worker has reset, or after this
constexpr std::size_t kFramesHeldDuringReset = 16;

ros::Time stampOf(std::int64_t stamp_ns) {
  ros::Time stamp;
  stamp.fromNSec(static_cast<std::uint64_t>(std::max<std::int64_t>(0, stamp_ns)));
  return stamp;
}

// An accepted loop's MapCorrection without its poses (WindowPublisher adds them).
carve_ros::MapCorrection loopMessage(const carve::loop::LoopEvent& event, std::uint32_t accepted,
                                     std::uint32_t rejected) {
  carve_ros::MapCorrection msg;
  msg.kind = "loop";
  msg.segment = static_cast<std::uint32_t>(std::max(0, event.segment));
  msg.stamp_a = stampOf(event.stamp_a);
  msg.stamp_b = stampOf(event.stamp_b);
  msg.correction_m = event.correction_m;
  msg.correction_deg = event.correction_deg;
  msg.optimisation_ms = event.optimise_ms;
  msg.loops_accepted = accepted;
  msg.loops_rejected = rejected;
  msg.graph_nodes = static_cast<std::uint32_t>(std::max(0, event.graph_nodes));
  msg.graph_edges = static_cast<std::uint32_t>(std::max(0, event.graph_edges));
  return msg;
}

// A re-level's MapCorrection without its poses.
carve_ros::MapCorrection levelMessage(const carve::loop::MapCorrectionEvent& event, int segment) {
  carve_ros::MapCorrection msg;
  msg.kind = "level";
  msg.segment = static_cast<std::uint32_t>(std::max(0, segment));
  msg.correction_deg = event.level_deg;
  msg.optimisation_ms = event.level_ms;
  return msg;
}
}  // namespace

class CarveNodelet : public nodelet::Nodelet {
 public:
  ~CarveNodelet() override { shutdown(); }

 private:
  // One unit of work for the worker thread.
  struct Job {
    enum class Kind { kProcess, kReset } kind = Kind::kProcess;
    std::string reason;                        // kReset: why (shown in diagnostics and the log)
    std::shared_ptr<std::promise<void>> done;  // kReset: set once the reset happened
  };

  void onInit() override;
  void onFrame(carve::Frame&& frame, const std_msgs::Header& header);
  void handle(Job& job);
  void onIdle();
  // Clears what waits, abandons the window in flight and queues the reset itself.
  std::shared_future<void> requestReset(const std::string& reason);
  void publishResults(const std::vector<carve::stream::WindowResult>& results, std::uint64_t epoch);
  // Feeds a published window to the MapBuilder (loops, re-levelling) and publishes what it
  // corrected.
  void correctMap(const carve::stream::WindowResult& result);
  void reportError(const std::string& what);
  bool resetService(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response);
  bool pauseService(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response);
  bool resumeService(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response);
  void shutdown();

  CarveNodeletConfig config_;
  std::unique_ptr<RosLogSinkHandle> log_sink_;
  std::unique_ptr<HealthMonitor> health_;
  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;
  ros::WallTimer diagnostics_timer_;  // wall time: a paused bag clock must not stop it
  std::unique_ptr<carve::stream::WindowEngine> engine_;
  std::unique_ptr<carve::stream::Pipeline> pipeline_;
  std::unique_ptr<carve::loop::MapBuilder> map_;  // worker thread
  int loop_segment_ = -1;                         // the segment the counts below belong to
  std::uint32_t segment_loops_accepted_ = 0, segment_loops_rejected_ = 0;
  std::unique_ptr<WindowPublisher> publisher_;
  std::shared_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  ros::ServiceServer reset_srv_, pause_srv_, resume_srv_;
  std::unique_ptr<carve::WorkerQueue<Job>> worker_;
  std::unique_ptr<ImuInput> imu_;              // ~use_imu
  std::unique_ptr<InputSynchronizer> inputs_;  // last: its callbacks use everything above

  std::atomic<bool> paused_{false};
  std::atomic<bool> shut_down_{false};
  std::atomic<std::uint64_t> reset_epoch_{0};  // results of an older epoch are not published

  std::mutex frame_mutex_;  // the frame callback's state
  ros::Time last_stamp_;
  int width_ = 0, height_ = 0;
  bool reset_pending_ = false;
  std::vector<carve::Frame> held_during_reset_;  // frames of the new chain, fed after the reset

  bool flushed_ = true;  // worker thread only
};

void CarveNodelet::onInit() {
  ros::NodeHandle& nh = getNodeHandle();
  ros::NodeHandle& pnh = getPrivateNodeHandle();
  log_sink_ = std::make_unique<RosLogSinkHandle>();
  ScopedLogName log_name(getName());
  std::string error;
  config_ = loadCarveNodeletConfig(pnh, &error);
  for (const auto& key : unknownParams(pnh, carveNodeletParams())) {
    NODELET_WARN("unknown parameter ~%s (ignored; config/carve.yaml lists the valid ones)",
                 key.c_str());
  }
  if (error.empty()) error = validate(config_);
  if (error.empty()) {
    try {
      engine_ = carve::stream::makeWindowEngine(config_.engine);
      pipeline_ = std::make_unique<carve::stream::Pipeline>(config_.pipeline, *engine_);
      carve::loop::MapBuilderConfig map_config;
      map_config.alignment = resolvedMapAlignment(config_);
      map_config.loop_closure = config_.loop_closure;
      map_config.relevel = config_.relevel;
      // The revisit check wants the calibration when the outputs use it.
      map_config.use_calibration =
          config_.pipeline.intrinsics.mode != carve::stream::IntrinsicsMode::kEstimated;
      map_ = std::make_unique<carve::loop::MapBuilder>(map_config, *engine_);
    } catch (const std::exception& e) {
      error = e.what();
    }
  }

  health_ = std::make_unique<HealthMonitor>(error.empty() ? config_.image_timeout_s : 5.0);
  diagnostics_ = std::make_unique<diagnostic_updater::Updater>(nh, pnh, getName());
  diagnostics_->setHardwareID("carve");
  diagnostics_->add("pipeline", [this](diagnostic_updater::DiagnosticStatusWrapper& status) {
    health_->report(status);
  });
  diagnostics_timer_ =
      nh.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) {
        try {
          diagnostics_->force_update();
        } catch (const std::exception& e) {
          reportError(std::string("diagnostics: ") + e.what());
        }
      });
  if (!error.empty()) {
    // Stay up, visibly broken: the manager and the other nodelets keep running.
    health_->setFatal(error);
    NODELET_ERROR("not running: %s", error.c_str());
    return;
  }

  publisher_ = std::make_unique<WindowPublisher>(nh, config_, *map_, getName());
  const InputNeeds needs = InputNeeds::from(config_);
  if (needs.pose || !config_.odom_frame.empty() || config_.use_imu) {
    tf_buffer_ = std::make_shared<tf2_ros::Buffer>(ros::Duration(30.0));
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_);
    publisher_->setTfBuffer(tf_buffer_);
  }
  if (config_.use_imu) {
    imu_ = std::make_unique<ImuInput>(nh, tf_buffer_, *health_, getName());
    publisher_->setImu(imu_.get());
  }
  carve::WorkerQueue<Job>::Options queue;
  queue.name = getName() + " worker";
  queue.capacity = 2;  // wake-ups: one process() drains every waiting keyframe
  queue.idle_timeout_s = config_.image_timeout_s;
  worker_ = std::make_unique<carve::WorkerQueue<Job>>(
      queue, [this](Job& job) { handle(job); },
      [this](const std::string& what) { reportError(what); }, [this] { onIdle(); });
  reset_srv_ = pnh.advertiseService("reset", &CarveNodelet::resetService, this);
  pause_srv_ = pnh.advertiseService("pause", &CarveNodelet::pauseService, this);
  resume_srv_ = pnh.advertiseService("resume", &CarveNodelet::resumeService, this);
  inputs_ = std::make_unique<InputSynchronizer>(
      nh, config_, tf_buffer_, *health_,
      [this](carve::Frame&& frame, const std_msgs::Header& header) {
        onFrame(std::move(frame), header);
      },
      getName());
  health_->setInputTopic(inputs_->imageTopic());
  health_->setLoopClosure(config_.loop_closure ? "on" : "off");
  NODELET_INFO(
      "CarveNodelet: engine %s, windows of %d (%d shared), intrinsics %s%s, listening on "
      "%s%s%s",
      engine_->name().c_str(), config_.pipeline.windows.window_size,
      config_.pipeline.windows.overlap,
      carve::stream::intrinsicsModeName(config_.pipeline.intrinsics.mode).c_str(),
      config_.rectified ? " (rectified images)" : "", inputs_->imageTopic().c_str(),
      imu_ ? ", gravity from " : "", imu_ ? imu_->topic().c_str() : "");
}

void CarveNodelet::onFrame(carve::Frame&& frame, const std_msgs::Header& header) {
  ScopedLogName log_name(getName());
  if (paused_ || shut_down_) return;
  try {
    std::string reset_reason;
    {
      std::lock_guard<std::mutex> lock(frame_mutex_);
      if (!last_stamp_.isZero() &&
          header.stamp + ros::Duration(config_.time_jump_back_s) < last_stamp_) {
        reset_reason = "time jumped back by " +
                       std::to_string((last_stamp_ - header.stamp).toSec()) + " s (bag loop?)";
      } else if (width_ != 0 && (width_ != frame.rgb.cols || height_ != frame.rgb.rows)) {
        reset_reason = "image size changed from " + std::to_string(width_) + "x" +
                       std::to_string(height_) + " to " + std::to_string(frame.rgb.cols) + "x" +
                       std::to_string(frame.rgb.rows);
      }
      width_ = frame.rgb.cols;
      height_ = frame.rgb.rows;
      last_stamp_ = header.stamp;
    }
    if (!reset_reason.empty()) {
      NODELET_WARN("%s on %s: resetting the pipeline", reset_reason.c_str(),
                   inputs_->imageTopic().c_str());
      requestReset(reset_reason);
    }
    {
      // Frames of the new chain wait while the reset is pending (it clears the buffer).
      std::lock_guard<std::mutex> lock(frame_mutex_);
      if (reset_pending_) {
        if (held_during_reset_.size() >= kFramesHeldDuringReset) {
          held_during_reset_.erase(held_during_reset_.begin());
          health_->noteDropped();
        }
        held_during_reset_.push_back(std::move(frame));
        return;
      }
    }
    if (pipeline_->enqueue(std::move(frame))) worker_->push(Job{});
  } catch (const std::exception& e) {
    reportError(std::string("frame callback: ") + e.what());
  }
}

std::shared_future<void> CarveNodelet::requestReset(const std::string& reason) {
  Job job;
  job.kind = Job::Kind::kReset;
  job.reason = reason;
  job.done = std::make_shared<std::promise<void>>();
  std::shared_future<void> done = job.done->get_future().share();
  {
    std::lock_guard<std::mutex> lock(frame_mutex_);
    reset_pending_ = true;
    held_during_reset_.clear();
  }
  ++reset_epoch_;
  engine_->cancel();  // the window in flight belongs to the old chain
  worker_->clear();
  worker_->push(std::move(job), /*keep=*/true);
  return done;
}

void CarveNodelet::handle(Job& job) {
  ScopedLogName log_name(getName());
  if (job.kind == Job::Kind::kReset) {
    engine_->clearCancel();
    pipeline_->reset();
    publisher_->reset();
    map_->reset();
    loop_segment_ = -1;
    segment_loops_accepted_ = segment_loops_rejected_ = 0;
    health_->noteReset(job.reason);
    flushed_ = true;
    std::vector<carve::Frame> held;
    {
      std::lock_guard<std::mutex> lock(frame_mutex_);
      reset_pending_ = false;
      held.swap(held_during_reset_);
    }
    job.done->set_value();
    bool any = false;
    for (auto& frame : held) any = pipeline_->enqueue(std::move(frame)) || any;
    if (!any) return;
  }
  if (paused_) return;  // keyframes wait in the pipeline's buffer until ~resume
  const std::uint64_t epoch = reset_epoch_;
  flushed_ = false;
  try {
    // One window at a time, each published before the next runs: frames keep arriving while
    // the engine works, so the buffer may not drain for as long as the stream goes on.
    while (!paused_ && !shut_down_ && epoch == reset_epoch_) {
      const std::vector<carve::stream::WindowResult> results = pipeline_->process(1);
      if (results.empty()) break;
      publishResults(results, epoch);
    }
  } catch (const carve::Cancelled&) {
    // A reset or shutdown abandoned the window in flight: its poses belong to the old chain.
  }
}

void CarveNodelet::onIdle() {
  // The stream went quiet (end of a bag, camera stopped): finish the tail window once.
  ScopedLogName log_name(getName());
  if (flushed_ || paused_) return;
  flushed_ = true;
  try {
    publishResults(pipeline_->flush(), reset_epoch_);
  } catch (const carve::Cancelled&) {
  }
}

void CarveNodelet::publishResults(const std::vector<carve::stream::WindowResult>& results,
                                  std::uint64_t epoch) {
  for (const auto& result : results) {
    if (epoch != reset_epoch_) return;  // a reset came meanwhile: these poses are stale
    if (result.new_segment && result.segment > 0) {
      NODELET_WARN("new segment %d: %s", result.segment, result.segment_reason.c_str());
    }
    const double publish_ms = publisher_->publish(result, pipeline_->scale());
    health_->noteWindow(result, publish_ms, pipeline_->stats());
    correctMap(result);
  }
}

void CarveNodelet::correctMap(const carve::stream::WindowResult& result) {
  if (result.rejected || result.frames.empty()) return;
  try {
    const carve::loop::MapBuilder::Update update = map_->addWindow(result);
    // Frames released late (they waited for TF) may follow newer keyframes: the loop closer
    // leaves them out of its graph.
    if (update.keyframes_skipped > 0) health_->noteLoopSkipped(update.keyframes_skipped);
    // Each accepted loop's message counts the segment's loops up to and including it.
    std::vector<std::pair<std::uint32_t, std::uint32_t>> counts;
    for (const carve::loop::LoopEvent& event : update.loops) {
      if (event.segment != loop_segment_) {
        loop_segment_ = event.segment;
        segment_loops_accepted_ = segment_loops_rejected_ = 0;
      }
      health_->noteLoop(event.accepted, event.correction_m, event.correction_deg, event.optimise_ms,
                        event.reason);
      if (event.accepted) {
        ++segment_loops_accepted_;
        counts.emplace_back(segment_loops_accepted_, segment_loops_rejected_);
      } else {
        ++segment_loops_rejected_;
        NODELET_DEBUG("loop %ld -> %ld rejected: %s", static_cast<long>(event.keyframe_b),
                      static_cast<long>(event.keyframe_a), event.reason.c_str());
      }
    }
    std::size_t loop_index = 0;
    for (const carve::loop::MapCorrectionEvent& c : update.corrections) {
      const bool loop = c.kind == carve::loop::MapCorrectionEvent::Kind::kLoop;
      // One loop correction per accepted loop, in order.
      carve_ros::MapCorrection msg =
          loop ? loopMessage(c.loop, counts.at(loop_index).first, counts.at(loop_index).second)
               : levelMessage(c, result.segment);
      loop_index += loop ? 1 : 0;
      const std::size_t replaced = publisher_->publishCorrection(std::move(msg), c.keyframes);
      if (loop) {
        const carve::loop::LoopEvent& e = c.loop;
        NODELET_INFO(
            "loop closed: keyframe %ld joined to %ld (drift %.3f / %.2f deg), %zu keyframes "
            "re-posed (up to %.3f / %.2f deg), %zu path poses, loop window %.0f ms, solve %.1f "
            "ms, graph %d nodes",
            static_cast<long>(e.keyframe_b), static_cast<long>(e.keyframe_a), e.drift_m,
            e.drift_deg, c.keyframes.size(), e.correction_m, e.correction_deg, replaced,
            e.measure_ms, e.optimise_ms, e.graph_nodes);
      } else {
        health_->noteLevel(c.level_deg);
        NODELET_INFO(
            "map re-levelled by %.2f deg (horizontal surfaces of %d of %d keyframes agree): %zu "
            "keyframes re-posed, %zu path poses",
            c.level_deg, c.supporting_keyframes, c.level_keyframes, c.keyframes.size(), replaced);
      }
    }
  } catch (const carve::Cancelled&) {
    throw;  // a reset or shutdown: handled where the window was run
  } catch (const std::exception& e) {
    health_->noteLoopError(std::string("map correction: ") + e.what());
    NODELET_ERROR_THROTTLE(5.0, "map correction: %s (this window stays uncorrected; carrying on)",
                           e.what());
  }
}

void CarveNodelet::reportError(const std::string& what) {
  if (health_) health_->noteError(what);
  NODELET_ERROR_THROTTLE(5.0, "%s (carrying on)", what.c_str());
}

bool CarveNodelet::resetService(std_srvs::Trigger::Request&,
                                std_srvs::Trigger::Response& response) try {
  const std::shared_future<void> done = requestReset("~reset service");
  if (done.wait_for(std::chrono::duration<double>(kResetWaitS)) == std::future_status::ready) {
    response.success = true;
    response.message = "pipeline reset: trajectory, path and windows cleared";
  } else {
    response.success = false;
    response.message = "reset queued, but the worker did not reach it within " +
                       std::to_string(kResetWaitS) + " s (it will reset after the current step)";
  }
  return true;
} catch (const std::exception& e) {
  reportError(std::string("~reset: ") + e.what());
  response.success = false;
  response.message = e.what();
  return true;
}

bool CarveNodelet::pauseService(std_srvs::Trigger::Request&,
                                std_srvs::Trigger::Response& response) {
  paused_ = true;
  worker_->clear();
  health_->setPaused(true);
  response.success = true;
  response.message = "paused: incoming images are ignored until ~resume";
  return true;
}

bool CarveNodelet::resumeService(std_srvs::Trigger::Request&,
                                 std_srvs::Trigger::Response& response) {
  paused_ = false;
  health_->setPaused(false);
  worker_->push(Job{});  // whatever keyframes were buffered before the pause
  response.success = true;
  response.message = "resumed";
  return true;
}

void CarveNodelet::shutdown() {
  // Inputs first (no new work), then abandon the window in flight, then join the worker.
  if (shut_down_.exchange(true)) return;
  diagnostics_timer_.stop();
  reset_srv_.shutdown();
  pause_srv_.shutdown();
  resume_srv_.shutdown();
  if (inputs_) inputs_->shutdown();
  if (imu_) imu_->shutdown();
  if (engine_) engine_->cancel();
  if (worker_) worker_->stop();
}

}  // namespace carve_ros

PLUGINLIB_EXPORT_CLASS(carve_ros::CarveNodelet, nodelet::Nodelet)
