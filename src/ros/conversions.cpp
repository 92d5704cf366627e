#include "carve_ros/ros/conversions.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include <sensor_msgs/image_encodings.h>
#include <boost/make_shared.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/camera_intrinsics.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/image_layout.h"
#include "carve_ros/core/common/image_rows.h"
#include "carve_ros/core/geometry/unprojection.h"

namespace carve_ros {
namespace enc = sensor_msgs::image_encodings;

carve::ImageLayout checkImageMessage(const sensor_msgs::Image& image, carve::ImageUse use) {
  carve::RawImageFields fields;
  fields.width = image.width;
  fields.height = image.height;
  fields.encoding = image.encoding;
  fields.is_bigendian = image.is_bigendian != 0;
  fields.step = image.step;
  fields.data_size = image.data.size();
  return carve::checkImageLayout(fields, use);
}

cv::Mat toRgb(const sensor_msgs::Image& image) {
  const carve::ImageLayout layout = checkImageMessage(image, carve::ImageUse::kColour);
  const std::string& e = layout.encoding;
  if (e == enc::RGB8) return carve::copyImageRows(layout, image.data.data(), image.data.size());
  // Converted straight from the message's rows: one pass, no intermediate copy.
  const cv::Mat rows = carve::imageRowsView(layout, image.data.data(), image.data.size());
  cv::Mat rgb;
  if (e == enc::BGR8) {
    cv::cvtColor(rows, rgb, cv::COLOR_BGR2RGB);
  } else if (e == enc::RGBA8) {
    cv::cvtColor(rows, rgb, cv::COLOR_RGBA2RGB);
  } else if (e == enc::BGRA8) {
    cv::cvtColor(rows, rgb, cv::COLOR_BGRA2RGB);
  } else if (e == enc::MONO8) {
    cv::cvtColor(rows, rgb, cv::COLOR_GRAY2RGB);
  } else if (e == enc::MONO16) {
    // Stretch 16-bit intensities to 8 bits the way cv_bridge does (divide by 256).
    cv::Mat mono8;
    rows.convertTo(mono8, CV_8U, 1.0 / 256.0);
    cv::cvtColor(mono8, rgb, cv::COLOR_GRAY2RGB);
  } else {
    throw carve::Error("image encoding '" + e + "' has no RGB conversion");  // table out of step
  }
  return rgb;
}

cv::Mat toDepthMetres(const sensor_msgs::Image& image) {
  const carve::ImageLayout layout = checkImageMessage(image, carve::ImageUse::kDepth);
  const cv::Mat rows = carve::imageRowsView(layout, image.data.data(), image.data.size());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat depth(rows.size(), CV_32FC1);
  if (layout.is_float) {  // 32FC1 metres: <= 0, NaN and inf are invalid
    for (int v = 0; v < rows.rows; ++v) {
      const float* in = rows.ptr<float>(v);
      float* out = depth.ptr<float>(v);
      for (int u = 0; u < rows.cols; ++u) {
        out[u] = std::isfinite(in[u]) && in[u] > 0.0f ? in[u] : nan;
      }
    }
    return depth;
  }
  // 16UC1 / mono16 millimetres: 0 is invalid.
  rows.convertTo(depth, CV_32F, 1e-3);
  depth.setTo(nan, rows == 0);
  return depth;
}

namespace {

// A dense copy of a CV_32FC1 or CV_8UC3 image into a message of the given encoding, built in
// place: the pixels are copied once, straight into the message (no zero fill first), exactly the
// message cv_bridge::CvImage::toImageMsg makes.
sensor_msgs::ImagePtr toImageMessage(const cv::Mat& image, const std::string& encoding,
                                     const std_msgs::Header& header) {
  auto msg = boost::make_shared<sensor_msgs::Image>();
  msg->header = header;
  msg->height = static_cast<std::uint32_t>(image.rows);
  msg->width = static_cast<std::uint32_t>(image.cols);
  msg->encoding = encoding;
  msg->is_bigendian = __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__;
  const std::size_t row_bytes = static_cast<std::size_t>(image.cols) * image.elemSize();
  msg->step = static_cast<std::uint32_t>(row_bytes);
  const std::size_t total = row_bytes * static_cast<std::size_t>(image.rows);
  if (image.isContinuous()) {
    msg->data.assign(image.data, image.data + total);
    return msg;
  }
  msg->data.reserve(total);
  for (int v = 0; v < image.rows; ++v) {
    const std::uint8_t* row = image.ptr(v);
    msg->data.insert(msg->data.end(), row, row + row_bytes);
  }
  return msg;
}

// One point of toOrganisedCloud's layout: x y z at 0 4 8, rgb at 12, confidence at 16, no
// padding (PCL's 32-byte PointXYZRGB layout would add 60 % to every copy and socket write).
struct CloudPoint {
  float xyz[3];
  std::uint32_t rgb;
  float confidence;
};
static_assert(sizeof(CloudPoint) == 20, "toOrganisedCloud's point_step");

}  // namespace

sensor_msgs::ImagePtr toFloatImage(const cv::Mat& image, const std_msgs::Header& header) {
  if (image.type() != CV_32FC1 || image.dims != 2) {
    throw carve::Error("toFloatImage: expected a CV_32FC1 image, got type " +
                       cv::typeToString(image.type()));
  }
  return toImageMessage(image, enc::TYPE_32FC1, header);
}

sensor_msgs::ImagePtr toRgbImage(const cv::Mat& rgb, const std_msgs::Header& header) {
  if (rgb.type() != CV_8UC3 || rgb.dims != 2) {
    throw carve::Error("toRgbImage: expected a CV_8UC3 RGB image, got type " +
                       cv::typeToString(rgb.type()));
  }
  return toImageMessage(rgb, enc::RGB8, header);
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

carve::CameraInfoFields cameraInfoFields(const sensor_msgs::CameraInfo& info) {
  carve::CameraInfoFields fields;
  fields.width = info.width;
  fields.height = info.height;
  fields.distortion_model = info.distortion_model;
  fields.D = info.D;
  std::copy(info.K.begin(), info.K.end(), fields.K.begin());
  std::copy(info.P.begin(), info.P.end(), fields.P.begin());
  return fields;
}

carve::geometry::PinholeCamera fromCameraInfo(const sensor_msgs::CameraInfo& info,
                                              carve::CameraMatrix matrix) {
  const carve::CameraIntrinsics k = carve::checkCameraIntrinsics(cameraInfoFields(info), matrix);
  return carve::geometry::PinholeCamera{k.fx, k.fy, k.cx, k.cy, k.width, k.height};
}

sensor_msgs::PointCloud2Ptr toOrganisedCloud(const cv::Mat& depth_m, const cv::Mat& rgb,
                                             const cv::Mat& confidence,
                                             const carve::geometry::PinholeCamera& camera,
                                             const std_msgs::Header& header) {
  if (depth_m.type() != CV_32FC1 || (!rgb.empty() && rgb.type() != CV_8UC3) ||
      (!confidence.empty() &&
       (confidence.type() != CV_32FC1 || confidence.size() != depth_m.size()))) {
    throw carve::Error(
        "toOrganisedCloud: expected CV_32FC1 depth, empty or CV_8UC3 rgb, empty or "
        "CV_32FC1 confidence of the depth's size; got " +
        cv::typeToString(depth_m.type()) + ", " + cv::typeToString(rgb.type()) + ", " +
        cv::typeToString(confidence.type()));
  }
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
  cloud->fields = {field("x", 0), field("y", 4), field("z", 8), field("rgb", 12),
                   field("confidence", 16)};
  cloud->point_step = sizeof(CloudPoint);
  const std::uint64_t row_step = std::uint64_t{cloud->point_step} * cloud->width;
  if (row_step > std::numeric_limits<std::uint32_t>::max()) {
    throw carve::Error("toOrganisedCloud: depth of width " + std::to_string(depth_m.cols) +
                       " does not fit a PointCloud2 row (row_step " + std::to_string(row_step) +
                       " > 2^32-1)");
  }
  cloud->row_step = static_cast<std::uint32_t>(row_step);
  const int width = depth_m.cols;

  // Per-column and per-row tables: the rays (the one pinhole routine, geometry::PixelRays) and
  // the colour pixel each depth pixel samples.
  const carve::geometry::PixelRays rays(camera, width, depth_m.rows);
  const double sx = rgb.empty() ? 0.0 : static_cast<double>(rgb.cols) / width;
  const double sy = rgb.empty() ? 0.0 : static_cast<double>(rgb.rows) / depth_m.rows;
  std::vector<int> rgb_col(rgb.empty() ? 0 : width);
  for (int u = 0; u < static_cast<int>(rgb_col.size()); ++u) {
    rgb_col[u] = std::min(rgb.cols - 1, static_cast<int>(u * sx));
  }

  // Each row is built in a cache-resident buffer and appended: the message's data is written
  // once, with no zero fill (std::vector<uint8_t> cannot grow uninitialised).
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<CloudPoint> row(static_cast<std::size_t>(width), CloudPoint{});
  const auto* row_bytes = reinterpret_cast<const std::uint8_t*>(row.data());
  cloud->data.reserve(static_cast<std::size_t>(cloud->row_step) * cloud->height);
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* depth_row = depth_m.ptr<float>(v);
    const float* confidence_row = confidence.empty() ? nullptr : confidence.ptr<float>(v);
    const cv::Vec3b* colour_row =
        rgb.empty() ? nullptr
                    : rgb.ptr<cv::Vec3b>(std::min(rgb.rows - 1, static_cast<int>(v * sy)));
    const double ray_y = rays.y[v];
    for (int u = 0; u < width; ++u) {
      CloudPoint& point = row[u];
      const float z = depth_row[u];
      // Computed for every pixel and then selected (no branch on the holes).
      const bool valid = carve::geometry::validDepth(z);
      point.xyz[0] = valid ? static_cast<float>(rays.x[u] * z) : nan;
      point.xyz[1] = valid ? static_cast<float>(ray_y * z) : nan;
      point.xyz[2] = valid ? z : nan;
      std::uint32_t packed = 0xffffffffu;  // white when there is no colour
      if (colour_row != nullptr) {
        const cv::Vec3b& c = colour_row[rgb_col[u]];
        packed = (0xffu << 24) | (static_cast<std::uint32_t>(c[0]) << 16) |
                 (static_cast<std::uint32_t>(c[1]) << 8) | c[2];
      }
      point.rgb = packed;
      point.confidence = confidence_row != nullptr ? confidence_row[u] : 1.0f;
    }
    cloud->data.insert(cloud->data.end(), row_bytes, row_bytes + cloud->row_step);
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
