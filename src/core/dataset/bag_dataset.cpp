#include "carve_ros/core/dataset/bag_dataset.h"

#include <algorithm>
#include <limits>
#include <map>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/log.h"
#include "internal/dataset_io.h"
#include "internal/ros_messages.h"
#include "internal/rosbag_reader.h"

namespace carve::dataset {

struct BagDataset::Stamped {
  std::int64_t stamp_ns = 0;
  internal::RosbagReader::MessageRef ref;
};

namespace {

std::string stripSlash(std::string name) {
  if (!name.empty() && name[0] == '/') name.erase(0, 1);
  return name;
}

std::string topicsOfType(const std::vector<internal::RosbagReader::Connection>& connections,
                         const std::string& type) {
  std::string out;
  for (const auto& c : connections) {
    if (c.type == type) out += (out.empty() ? "" : ", ") + c.topic;
  }
  return out.empty() ? "none" : out;
}

std::string parentNamespace(const std::string& topic) {
  const auto slash = topic.rfind('/');
  return slash == std::string::npos ? std::string() : topic.substr(0, slash);
}

}  // namespace

std::string BagDataset::Config::validate() const {
  if (!(max_dt_s >= 0.0)) return "max_dt_s must be >= 0";
  if (gt_frame.empty() || world_frame.empty()) return "gt_frame and world_frame must be set";
  return {};
}

BagDataset::~BagDataset() = default;

std::size_t BagDataset::size() const { return images_.size(); }

BagDataset::BagDataset(const Config& config) : config_(config) {
  if (const auto error = config_.validate(); !error.empty()) {
    throw Error("bag:" + config_.file.string() + ": " + error);
  }
  reader_ = std::make_unique<internal::RosbagReader>(config_.file);
  const std::string where = "bag: " + config_.file.string();

  // Pass 1 collects all messages by connection; topics are chosen once connections are known
  // (a bag may store its connection records after the chunks).
  std::map<std::uint32_t, std::vector<Stamped>> by_connection;
  std::vector<std::pair<std::int64_t, geometry::PinholeCamera>> infos;
  std::vector<std::pair<std::int64_t, Eigen::Isometry3d>> poses;
  std::map<std::uint32_t, std::vector<std::vector<std::uint8_t>>> small_messages;
  reader_->scan([&](const internal::RosbagReader::MessageRef& ref, const std::uint8_t* data) {
    Stamped s;
    s.ref = ref;
    const auto* connection = reader_->connection(ref.connection);
    if (connection != nullptr && connection->type == "sensor_msgs/Image") {
      s.stamp_ns = internal::decodeHeaderOnly(data, ref.size, where).stamp_ns;
      small_messages[ref.connection].emplace_back();
    } else {
      // CameraInfo and TF are small: keep their bytes to decode once the topics are known.
      small_messages[ref.connection].emplace_back(data, data + ref.size);
    }
    by_connection[ref.connection].push_back(s);
  });
  const auto& connections = reader_->connections();
  auto findTopic = [&](const std::string& type, auto&& accept) -> std::string {
    for (const auto& c : connections) {
      if (c.type == type && accept(c.topic)) return c.topic;
    }
    return {};
  };
  auto isImageTopic = [&](const std::string& topic) {
    for (const auto& c : connections) {
      if (c.topic == topic) return c.type == "sensor_msgs/Image";
    }
    return false;
  };

  image_topic_ =
      config_.image_topic.empty()
          ? findTopic("sensor_msgs/Image",
                      [](const std::string& t) { return t.find("depth") == std::string::npos; })
          : config_.image_topic;
  if (image_topic_.empty() || !isImageTopic(image_topic_)) {
    throw Error(where + ": image topic '" + image_topic_ +
                "' is not a sensor_msgs/Image topic of this bag (Image topics: " +
                topicsOfType(connections, "sensor_msgs/Image") + ")");
  }
  if (config_.depth_topic != "none") {
    depth_topic_ =
        config_.depth_topic.empty()
            ? findTopic("sensor_msgs/Image",
                        [](const std::string& t) { return t.find("depth") != std::string::npos; })
            : config_.depth_topic;
    if (!depth_topic_.empty() && !isImageTopic(depth_topic_)) {
      throw Error(where + ": depth topic '" + depth_topic_ +
                  "' is not a sensor_msgs/Image topic (Image topics: " +
                  topicsOfType(connections, "sensor_msgs/Image") + ")");
    }
  }
  if (config_.info_topic != "none") {
    const std::string ns = parentNamespace(image_topic_);
    info_topic_ = config_.info_topic;
    if (info_topic_.empty()) {
      info_topic_ = findTopic("sensor_msgs/CameraInfo",
                              [&](const std::string& t) { return parentNamespace(t) == ns; });
    }
    if (info_topic_.empty()) {
      info_topic_ = findTopic("sensor_msgs/CameraInfo", [](const std::string&) { return true; });
    }
  }

  const std::string gt_frame = stripSlash(config_.gt_frame);
  const std::string world_frame = stripSlash(config_.world_frame);
  for (const auto& c : connections) {
    auto& messages = by_connection[c.id];
    auto& bytes = small_messages[c.id];
    if (c.topic == image_topic_ || c.topic == depth_topic_) {
      auto& target = c.topic == image_topic_ ? images_ : depths_;
      target.insert(target.end(), messages.begin(), messages.end());
    } else if (c.topic == info_topic_ && c.type == "sensor_msgs/CameraInfo") {
      for (const auto& b : bytes) {
        const auto info = internal::decodeCameraInfo(b.data(), b.size(), where + " " + c.topic);
        if (info.K[0] > 0.0 && info.K[4] > 0.0) {
          infos.emplace_back(info.header.stamp_ns,
                             geometry::PinholeCamera{info.K[0], info.K[4], info.K[2], info.K[5],
                                                     info.width, info.height});
        }
      }
    } else if (c.type == "tf2_msgs/TFMessage") {
      for (const auto& b : bytes) {
        for (const auto& t : internal::decodeTfMessage(b.data(), b.size(), where + " " + c.topic)) {
          if (t.header.frame_id == world_frame && t.child_frame_id == gt_frame) {
            poses.emplace_back(t.header.stamp_ns, t.T_parent_child);
          }
        }
      }
    }
  }
  auto byStamp = [](const auto& a, const auto& b) { return a.stamp_ns < b.stamp_ns; };
  std::stable_sort(images_.begin(), images_.end(), byStamp);
  std::stable_sort(depths_.begin(), depths_.end(), byStamp);
  for (const auto& d : depths_) depth_stamps_.push_back(d.stamp_ns);
  auto byFirst = [](const auto& a, const auto& b) { return a.first < b.first; };
  std::stable_sort(infos.begin(), infos.end(), byFirst);
  std::stable_sort(poses.begin(), poses.end(), byFirst);
  for (const auto& [stamp, camera] : infos) {
    info_stamps_.push_back(stamp);
    infos_.push_back(camera);
  }
  for (const auto& [stamp, pose] : poses) {
    tf_stamps_.push_back(stamp);
    tf_poses_.push_back(pose);
  }
  if (images_.empty()) throw Error(where + ": no messages on image topic " + image_topic_);
  CARVE_LOG(kInfo) << description() << ": image " << image_topic_ << ", depth "
                   << (depth_topic_.empty() ? "none" : depth_topic_) << " (" << depths_.size()
                   << "), info " << (info_topic_.empty() ? "none" : info_topic_) << " ("
                   << infos_.size() << "), " << world_frame << "->" << gt_frame << " ("
                   << tf_poses_.size() << ")";
}

Frame BagDataset::frame(std::size_t index) const {
  if (index >= images_.size()) {
    throw Error("bag: frame " + std::to_string(index) + " out of range (size " +
                std::to_string(images_.size()) + ")");
  }
  const std::string where = "bag: " + config_.file.string() + " " + image_topic_;
  const auto image = internal::decodeImage(reader_->readMessage(images_[index].ref), where);
  Frame frame;
  frame.index = static_cast<std::int64_t>(index);
  frame.stamp_ns = image.header.stamp_ns;
  frame.name = image_topic_ + "/" + std::to_string(index);
  if (image.image.type() == CV_8UC3) {
    frame.rgb = image.image;
  } else if (image.image.type() == CV_8UC1) {
    cv::cvtColor(image.image, frame.rgb, cv::COLOR_GRAY2RGB);
  } else {
    throw Error(where + ": colour image expected (rgb8, bgr8, mono8), got " + image.encoding);
  }
  const auto max_dt_ns = internal::secondsToNs(config_.max_dt_s);
  if (const auto k = internal::nearestStamp(depth_stamps_, frame.stamp_ns, max_dt_ns)) {
    const std::string depth_where = "bag: " + config_.file.string() + " " + depth_topic_;
    const auto depth = internal::decodeImage(reader_->readMessage(depths_[*k].ref), depth_where);
    cv::Mat depth_m;
    if (depth.image.type() == CV_16UC1) {
      depth.image.convertTo(depth_m, CV_32FC1, 1e-3);  // REP 118: mm, 0 = invalid
    } else if (depth.image.type() == CV_32FC1) {
      depth_m = depth.image.clone();
      cv::patchNaNs(depth_m, 0.0);
    } else {
      throw Error(depth_where + ": depth must be 16UC1 or 32FC1, got " + depth.encoding);
    }
    frame.ground_truth.depth_m = depth_m;
  }
  if (const auto k = internal::nearestStamp(tf_stamps_, frame.stamp_ns, max_dt_ns)) {
    frame.ground_truth.T_W_C = tf_poses_[*k];
  }
  // CameraInfo usually comes with every image, but a latched one is fine too: take the nearest.
  if (const auto k = internal::nearestStamp(info_stamps_, frame.stamp_ns,
                                            std::numeric_limits<std::int64_t>::max() / 2)) {
    auto camera = infos_[*k];
    if (camera.width > 0 && camera.width != frame.rgb.cols) {
      const double s = static_cast<double>(frame.rgb.cols) / camera.width;
      camera = camera.scaled(s, s, frame.rgb.cols, frame.rgb.rows);
    }
    camera.width = frame.rgb.cols;
    camera.height = frame.rgb.rows;
    frame.ground_truth.camera = camera;
  }
  return frame;
}

std::string BagDataset::description() const {
  return "bag:" + config_.file.string() + " (" + std::to_string(images_.size()) + " frames)";
}

}  // namespace carve::dataset
