// CarveNodelet: camera frames in; depth, CameraInfo, PointCloud2, pose, path, window and TF out.
// The nodelet only converts and schedules; the core (carve::stream::Pipeline) does the work.

#include <atomic>
#include <memory>
#include <mutex>
#include <string>

#include <diagnostic_updater/diagnostic_updater.h>
#include <image_transport/image_transport.h>
#include <nodelet/nodelet.h>
#include <pluginlib/class_list_macros.hpp>
#include <ros/ros.h>
#include <sensor_msgs/Image.h>

#include "carve_ros/ros/carve_params.h"
#include "carve_ros/ros/topics.h"

namespace carve_ros {

class CarveNodelet : public nodelet::Nodelet {
 private:
  void onInit() override;
  void imageCallback(const sensor_msgs::ImageConstPtr& image);
  void produceDiagnostics(diagnostic_updater::DiagnosticStatusWrapper& status);

  CarveNodeletConfig config_;
  std::string config_error_;  // non-empty: the nodelet stays up in an error state
  std::unique_ptr<image_transport::ImageTransport> image_transport_;
  image_transport::Subscriber image_sub_;
  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;
  ros::Timer diagnostics_timer_;

  std::mutex stats_mutex_;
  ros::WallTime last_image_wall_;
  std::uint64_t images_received_ = 0;
  std::uint64_t images_at_last_report_ = 0;
  ros::WallTime last_report_wall_;
};

void CarveNodelet::onInit() {
  ros::NodeHandle& nh = getNodeHandle();
  ros::NodeHandle& pnh = getPrivateNodeHandle();
  config_ = loadCarveNodeletConfig(pnh);
  for (const auto& key : unknownParams(pnh, carveNodeletParams())) {
    NODELET_WARN("unknown parameter ~%s (ignored; see config/carve.yaml for the valid ones)",
                 key.c_str());
  }
  config_error_ = validate(config_);
  if (!config_error_.empty()) {
    NODELET_ERROR("configuration error, no output will be produced: %s", config_error_.c_str());
  }

  diagnostics_ = std::make_unique<diagnostic_updater::Updater>(nh, pnh, getName());
  diagnostics_->setHardwareID("carve");
  diagnostics_->add("pipeline", this, &CarveNodelet::produceDiagnostics);
  diagnostics_timer_ = nh.createTimer(ros::Duration(1.0), [this](const ros::TimerEvent&) {
    diagnostics_->update();
  });

  last_report_wall_ = ros::WallTime::now();
  image_transport_ = std::make_unique<image_transport::ImageTransport>(nh);
  image_sub_ = image_transport_->subscribe(topics::kImage, 2, &CarveNodelet::imageCallback, this);
  NODELET_INFO("CarveNodelet ready: engine=%s device=%s, listening on %s",
               config_.engine.c_str(), config_.device.c_str(), image_sub_.getTopic().c_str());
}

void CarveNodelet::imageCallback(const sensor_msgs::ImageConstPtr&) {
  std::lock_guard<std::mutex> lock(stats_mutex_);
  ++images_received_;
  last_image_wall_ = ros::WallTime::now();
}

void CarveNodelet::produceDiagnostics(diagnostic_updater::DiagnosticStatusWrapper& status) {
  std::lock_guard<std::mutex> lock(stats_mutex_);
  const ros::WallTime now = ros::WallTime::now();
  const double elapsed = (now - last_report_wall_).toSec();
  const double rate = elapsed > 0 ? (images_received_ - images_at_last_report_) / elapsed : 0.0;
  images_at_last_report_ = images_received_;
  last_report_wall_ = now;

  status.add("engine", config_.engine);
  status.add("input topic", image_sub_.getTopic());
  status.add("images received", images_received_);
  status.add("input rate (Hz)", rate);
  if (!config_error_.empty()) {
    status.summary(diagnostic_msgs::DiagnosticStatus::ERROR, config_error_);
    return;
  }
  const bool stale = images_received_ == 0 ||
                     (now - last_image_wall_).toSec() > config_.image_timeout_s;
  if (stale) {
    status.summaryf(diagnostic_msgs::DiagnosticStatus::WARN, "no image on %s for %.0f s",
                    image_sub_.getTopic().c_str(), config_.image_timeout_s);
    return;
  }
  status.summary(diagnostic_msgs::DiagnosticStatus::OK, "receiving images");
}

}  // namespace carve_ros

PLUGINLIB_EXPORT_CLASS(carve_ros::CarveNodelet, nodelet::Nodelet)
