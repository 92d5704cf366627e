#include "carve_ros/ros/conversions.h"

#include <cmath>
#include <cstring>
#include <limits>

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/image_encodings.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <boost/make_shared.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"

namespace carve_ros {
namespace enc = sensor_msgs::image_encodings;

cv::Mat toRgb(const sensor_msgs::Image& image) {
  if (image.width == 0 || image.height == 0) {
    throw carve::Error("image is empty (" + std::to_string(image.width) + "x" +
                       std::to_string(image.height) + ")");
  }
  const std::string& e = image.encoding;
  if (e != enc::RGB8 && e != enc::BGR8 && e != enc::RGBA8 && e != enc::BGRA8 && e != enc::MONO8 &&
      e != enc::MONO16) {
    throw carve::Error("image encoding '" + e +
                       "' is not supported; valid: rgb8, bgr8, rgba8, bgra8, mono8, mono16");
  }
  if (image.step < image.width * enc::numChannels(e) * (enc::bitDepth(e) / 8) ||
      image.data.size() < static_cast<std::size_t>(image.step) * image.height) {
    throw carve::Error("image data (" + std::to_string(image.data.size()) + " bytes, step " +
                       std::to_string(image.step) + ") is too small for " +
                       std::to_string(image.width) + "x" + std::to_string(image.height) + " " + e);
  }
  if (e == enc::MONO16) {
    // Stretch 16-bit intensities to 8 bits the way cv_bridge does (divide by 256).
    cv_bridge::CvImageConstPtr mono = cv_bridge::toCvCopy(image, enc::MONO16);
    cv::Mat mono8;
    mono->image.convertTo(mono8, CV_8U, 1.0 / 256.0);
    cv::Mat rgb;
    cv::cvtColor(mono8, rgb, cv::COLOR_GRAY2RGB);
    return rgb;
  }
  return cv_bridge::toCvCopy(image, enc::RGB8)->image;
}

cv::Mat toDepthMetres(const sensor_msgs::Image& image) {
  if (image.encoding == enc::TYPE_32FC1) {
    cv::Mat depth = cv_bridge::toCvCopy(image, enc::TYPE_32FC1)->image;
    cv::Mat invalid = depth <= 0;  // NaN compares false: stays NaN
    depth.setTo(std::numeric_limits<float>::quiet_NaN(), invalid);
    return depth;
  }
  if (image.encoding == enc::TYPE_16UC1 || image.encoding == enc::MONO16) {
    cv::Mat mm = cv_bridge::toCvCopy(image, enc::TYPE_16UC1)->image;
    cv::Mat depth;
    mm.convertTo(depth, CV_32F, 1e-3);
    depth.setTo(std::numeric_limits<float>::quiet_NaN(), mm == 0);
    return depth;
  }
  throw carve::Error("depth encoding '" + image.encoding +
                     "' is not supported; valid: 32FC1 (m), 16UC1 (mm)");
}

sensor_msgs::ImagePtr toFloatImage(const cv::Mat& image, const std_msgs::Header& header) {
  CV_Assert(image.type() == CV_32FC1);
  return cv_bridge::CvImage(header, enc::TYPE_32FC1, image).toImageMsg();
}

sensor_msgs::CameraInfoPtr toCameraInfo(const carve::geometry::PinholeCamera& camera,
                                        const std_msgs::Header& header) {
  auto info = boost::make_shared<sensor_msgs::CameraInfo>();
  info->header = header;
  info->width = camera.width;
  info->height = camera.height;
  info->distortion_model = "plumb_bob";
  info->D.assign(5, 0.0);
  info->K = {camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0};
  info->R = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
  info->P = {camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0};
  return info;
}

carve::geometry::PinholeCamera fromCameraInfo(const sensor_msgs::CameraInfo& info) {
  return carve::geometry::PinholeCamera{info.K[0],
                                        info.K[4],
                                        info.K[2],
                                        info.K[5],
                                        static_cast<int>(info.width),
                                        static_cast<int>(info.height)};
}

sensor_msgs::PointCloud2Ptr toOrganisedCloud(const cv::Mat& depth_m, const cv::Mat& rgb,
                                             const cv::Mat& confidence,
                                             const carve::geometry::PinholeCamera& camera,
                                             const std_msgs::Header& header) {
  CV_Assert(depth_m.type() == CV_32FC1);
  CV_Assert(rgb.empty() || rgb.type() == CV_8UC3);
  CV_Assert(confidence.empty() ||
            (confidence.type() == CV_32FC1 && confidence.size() == depth_m.size()));
  auto cloud = boost::make_shared<sensor_msgs::PointCloud2>();
  cloud->header = header;
  cloud->height = depth_m.rows;
  cloud->width = depth_m.cols;
  cloud->is_bigendian = false;
  cloud->is_dense = false;
  auto field = [](const char* name, std::uint32_t offset) {
    sensor_msgs::PointField f;
    f.name = name;
    f.offset = offset;
    f.datatype = sensor_msgs::PointField::FLOAT32;
    f.count = 1;
    return f;
  };
  cloud->fields = {field("x", 0), field("y", 4), field("z", 8), field("rgb", 16),
                   field("confidence", 20)};
  cloud->point_step = 32;
  cloud->row_step = cloud->point_step * cloud->width;
  cloud->data.assign(static_cast<std::size_t>(cloud->row_step) * cloud->height, 0);

  const float nan = std::numeric_limits<float>::quiet_NaN();
  const double sx = rgb.empty() ? 0.0 : static_cast<double>(rgb.cols) / depth_m.cols;
  const double sy = rgb.empty() ? 0.0 : static_cast<double>(rgb.rows) / depth_m.rows;
  for (int v = 0; v < depth_m.rows; ++v) {
    std::uint8_t* row = &cloud->data[static_cast<std::size_t>(v) * cloud->row_step];
    for (int u = 0; u < depth_m.cols; ++u) {
      std::uint8_t* point = row + static_cast<std::size_t>(u) * cloud->point_step;
      const float z = depth_m.at<float>(v, u);
      float xyz[3] = {nan, nan, nan};
      if (std::isfinite(z) && z > 0.0f) {
        xyz[0] = static_cast<float>((u - camera.cx) / camera.fx * z);
        xyz[1] = static_cast<float>((v - camera.cy) / camera.fy * z);
        xyz[2] = z;
      }
      std::memcpy(point, xyz, sizeof(xyz));
      std::uint32_t packed = 0xffffffffu;  // white when there is no colour
      if (!rgb.empty()) {
        const cv::Vec3b& c = rgb.at<cv::Vec3b>(std::min(rgb.rows - 1, static_cast<int>(v * sy)),
                                               std::min(rgb.cols - 1, static_cast<int>(u * sx)));
        packed = (0xffu << 24) | (static_cast<std::uint32_t>(c[0]) << 16) |
                 (static_cast<std::uint32_t>(c[1]) << 8) | c[2];
      }
      std::memcpy(point + 16, &packed, sizeof(packed));
      const float conf = confidence.empty() ? 1.0f : confidence.at<float>(v, u);
      std::memcpy(point + 20, &conf, sizeof(conf));
    }
  }
  return cloud;
}

geometry_msgs::Pose toPose(const Eigen::Isometry3d& T) {
  geometry_msgs::Pose pose;
  const Eigen::Quaterniond q(T.rotation());
  pose.position.x = T.translation().x();
  pose.position.y = T.translation().y();
  pose.position.z = T.translation().z();
  pose.orientation.x = q.x();
  pose.orientation.y = q.y();
  pose.orientation.z = q.z();
  pose.orientation.w = q.w();
  return pose;
}

Eigen::Isometry3d fromPose(const geometry_msgs::Pose& pose) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translate(Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z));
  T.rotate(Eigen::Quaterniond(pose.orientation.w, pose.orientation.x, pose.orientation.y,
                              pose.orientation.z)
               .normalized());
  return T;
}

geometry_msgs::TransformStamped toTransform(const Eigen::Isometry3d& T_parent_child,
                                            const std_msgs::Header& header,
                                            const std::string& child_frame) {
  geometry_msgs::TransformStamped transform;
  transform.header = header;
  transform.child_frame_id = child_frame;
  const geometry_msgs::Pose pose = toPose(T_parent_child);
  transform.transform.translation.x = pose.position.x;
  transform.transform.translation.y = pose.position.y;
  transform.transform.translation.z = pose.position.z;
  transform.transform.rotation = pose.orientation;
  return transform;
}

Eigen::Isometry3d fromTransform(const geometry_msgs::Transform& transform) {
  geometry_msgs::Pose pose;
  pose.position.x = transform.translation.x;
  pose.position.y = transform.translation.y;
  pose.position.z = transform.translation.z;
  pose.orientation = transform.rotation;
  return fromPose(pose);
}

}  // namespace carve_ros
