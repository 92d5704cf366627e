// DecompressNodelet: sensor_msgs/CompressedImage (JPEG/PNG) on `in/compressed` -> rgb8
// sensor_msgs/Image on `out`, with the same decoder and checks as CarveNodelet's
// ~transport: compressed. It exists for image_proc's nodelets, which take raw images only and
// find no compressed image_transport plugin in Debian: carve.launch puts it in front of
// image_proc/rectify when transport:=compressed and rectify:=true (zero copy in one manager).
// Lazy like image_proc: it subscribes only while `out` has subscribers.

#include <mutex>
#include <string>

#include <nodelet/nodelet.h>
#include <ros/ros.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <pluginlib/class_list_macros.hpp>

#include "carve_ros/ros/compressed_conversions.h"
#include "carve_ros/ros/conversions.h"

namespace carve_ros {

class DecompressNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    ros::NodeHandle& nh = getNodeHandle();
    in_topic_ = nh.resolveName("in") + "/compressed";
    const auto connection = [this](const ros::SingleSubscriberPublisher&) { connect(); };
    pub_ = nh.advertise<sensor_msgs::Image>("out", 4, connection, connection);
  }

  void connect() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (pub_.getNumSubscribers() == 0) {
      sub_.shutdown();
    } else if (!sub_) {
      sub_ = getNodeHandle().subscribe(in_topic_, 4, &DecompressNodelet::callback, this);
    }
  }

  void callback(const sensor_msgs::CompressedImageConstPtr& image) try {
    pub_.publish(toRgbImage(toRgb(*image), image->header));
  } catch (const std::exception& e) {
    // A corrupt frame is dropped; nothing escapes a callback (it would end the manager).
    ++dropped_;
    NODELET_WARN_THROTTLE(5.0, "dropping a message on %s (%lu so far): %s", in_topic_.c_str(),
                          static_cast<unsigned long>(dropped_), e.what());
  }

  std::mutex mutex_;
  std::string in_topic_;
  ros::Publisher pub_;
  ros::Subscriber sub_;
  std::uint64_t dropped_ = 0;
};

}  // namespace carve_ros

PLUGINLIB_EXPORT_CLASS(carve_ros::DecompressNodelet, nodelet::Nodelet)
