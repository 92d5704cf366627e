#include "carve_ros/ros/map_conversions.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>

#include <sensor_msgs/point_cloud2_iterator.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/point_cloud_layout.h"

namespace carve_ros {

OctomapMsg toOctomapMsg(const carve::mapping::OctomapMessageData& data,
                        const std_msgs::Header& header) {
  OctomapMsg msg;
  msg.header = header;
  msg.binary = data.binary;
  msg.id = data.id;
  msg.resolution = data.resolution_m;
  msg.data.resize(data.data.size());
  std::memcpy(msg.data.data(), data.data.data(), data.data.size());
  return msg;
}

namespace {

// octomap_server's height colour map: hue from z.
std_msgs::ColorRGBA heightColor(double h) {
  std_msgs::ColorRGBA color;
  color.a = 1.0;
  h = std::fmod(std::fmod(h, 1.0) + 1.0, 1.0) * 6.0;
  const int i = static_cast<int>(std::floor(h));
  double f = h - i;
  if (!(i & 1)) f = 1 - f;
  const double n = 1 - f;  // saturation and value are 1
  switch (i) {
    case 6:
    case 0:
      color.r = 1;
      color.g = n;
      color.b = 0;
      break;
    case 1:
      color.r = n;
      color.g = 1;
      color.b = 0;
      break;
    case 2:
      color.r = 0;
      color.g = 1;
      color.b = n;
      break;
    case 3:
      color.r = 0;
      color.g = n;
      color.b = 1;
      break;
    case 4:
      color.r = n;
      color.g = 0;
      color.b = 1;
      break;
    default:
      color.r = 1;
      color.g = 0;
      color.b = n;
      break;
  }
  return color;
}

}  // namespace

visualization_msgs::MarkerArray toMarkerArray(const carve::mapping::OccupiedVoxels& voxels,
                                              const std_msgs::Header& header) {
  double min_z = 1e9, max_z = -1e9;
  for (const auto& level : voxels.levels) {
    for (const auto& c : level.centers_W) {
      min_z = std::min<double>(min_z, c.z());
      max_z = std::max<double>(max_z, c.z());
    }
  }
  const double range = std::max(1e-3, max_z - min_z);
  visualization_msgs::MarkerArray array;
  for (std::size_t d = 0; d < voxels.levels.size(); ++d) {
    const auto& level = voxels.levels[d];
    visualization_msgs::Marker marker;
    marker.header = header;
    marker.ns = "map";
    marker.id = static_cast<int>(d);
    marker.type = visualization_msgs::Marker::CUBE_LIST;
    marker.scale.x = marker.scale.y = marker.scale.z = level.size_m;
    marker.pose.orientation.w = 1.0;
    marker.color.r = marker.color.g = marker.color.b = 0.5;
    marker.color.a = 1.0;
    for (std::size_t i = 0; i < level.centers_W.size(); ++i) {
      const auto& c = level.centers_W[i];
      geometry_msgs::Point p;
      p.x = c.x();
      p.y = c.y();
      p.z = c.z();
      marker.points.push_back(p);
      if (i < level.colors.size()) {
        std_msgs::ColorRGBA color;
        color.r = level.colors[i][0] / 255.0f;
        color.g = level.colors[i][1] / 255.0f;
        color.b = level.colors[i][2] / 255.0f;
        color.a = 1.0f;
        marker.colors.push_back(color);
      } else {
        marker.colors.push_back(heightColor((c.z() - min_z) / range * 0.8));
      }
    }
    marker.action = marker.points.empty() ? visualization_msgs::Marker::DELETE
                                          : visualization_msgs::Marker::ADD;
    array.markers.push_back(marker);
  }
  return array;
}

sensor_msgs::PointCloud2 toCentersCloud(const carve::mapping::OccupiedVoxels& voxels,
                                        const std_msgs::Header& header) {
  const auto centers = voxels.allCenters();
  sensor_msgs::PointCloud2 cloud;
  cloud.header = header;
  sensor_msgs::PointCloud2Modifier modifier(cloud);
  modifier.setPointCloud2FieldsByString(1, "xyz");
  modifier.resize(centers.size());
  sensor_msgs::PointCloud2Iterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
  for (const auto& c : centers) {
    *x = c.x();
    *y = c.y();
    *z = c.z();
    ++x, ++y, ++z;
  }
  return cloud;
}

nav_msgs::OccupancyGrid toOccupancyGrid(const carve::mapping::OccupancyGrid2D& grid,
                                        const std_msgs::Header& header) {
  nav_msgs::OccupancyGrid msg;
  msg.header = header;
  msg.info.map_load_time = header.stamp;
  msg.info.resolution = static_cast<float>(grid.resolution_m);
  msg.info.width = grid.width;
  msg.info.height = grid.height;
  msg.info.origin.position.x = grid.origin_W.x();
  msg.info.origin.position.y = grid.origin_W.y();
  msg.info.origin.orientation.w = 1.0;
  msg.data = grid.data;
  return msg;
}

namespace {

template <typename T>
T readValue(const std::uint8_t* p, bool swap) {
  static_assert(sizeof(T) == 4, "4-byte fields only");
  std::uint8_t bytes[4];
  std::memcpy(bytes, p, 4);
  if (swap) {
    std::swap(bytes[0], bytes[3]);
    std::swap(bytes[1], bytes[2]);
  }
  T value;
  std::memcpy(&value, bytes, 4);
  return value;
}

}  // namespace

carve::PointCloudLayout checkCloudMessage(const sensor_msgs::PointCloud2& cloud) {
  carve::PointCloudFields fields;
  fields.fields.reserve(cloud.fields.size());
  for (const auto& f : cloud.fields)
    fields.fields.push_back({f.name, f.offset, f.datatype, f.count});
  fields.width = cloud.width;
  fields.height = cloud.height;
  fields.point_step = cloud.point_step;
  fields.row_step = cloud.row_step;
  fields.is_bigendian = cloud.is_bigendian != 0;
  fields.data_size = cloud.data.size();
  return carve::checkPointCloudLayout(fields);
}

namespace {

// The kept points of a checked cloud, read through row pointers. Every visited point is written
// at the next free slot of the vectors, sized for all of them, and kept (the slot advanced) when
// finite: no allocation and no branch per point. The vectors are then cut to the kept points.
// kSwap reads the other byte order.
template <bool kSwap>
void decodeCloud(const std::uint8_t* data, const carve::PointCloudLayout& layout,
                 std::size_t col_stride, std::size_t row_stride, std::size_t visited,
                 carve::PointCloud& out) {
  const bool has_rgb = layout.rgb.has_value();
  const bool has_confidence = layout.confidence.has_value();
  const std::size_t rgb = layout.rgb.value_or(0);
  const std::size_t confidence = layout.confidence.value_or(0);
  out.points.resize(visited);
  if (has_rgb) out.colors.resize(visited);
  if (has_confidence) out.confidence.resize(visited);
  Eigen::Vector3f* points = out.points.data();
  carve::Rgb* colors = out.colors.data();
  float* confidences = out.confidence.data();
  std::size_t kept = 0;
  for (std::size_t v = 0; v < layout.height; v += row_stride) {
    const std::uint8_t* row = data + layout.pointOffset(0, v);
    for (std::size_t u = 0; u < layout.width; u += col_stride) {
      const std::uint8_t* p = row + u * layout.point_step;
      const float x = readValue<float>(p + layout.x, kSwap);
      const float y = readValue<float>(p + layout.y, kSwap);
      const float z = readValue<float>(p + layout.z, kSwap);
      points[kept] = Eigen::Vector3f(x, y, z);
      if (has_rgb) {
        const auto packed = readValue<std::uint32_t>(p + rgb, kSwap);
        colors[kept] = {static_cast<std::uint8_t>((packed >> 16) & 0xff),
                        static_cast<std::uint8_t>((packed >> 8) & 0xff),
                        static_cast<std::uint8_t>(packed & 0xff)};
      }
      if (has_confidence) confidences[kept] = readValue<float>(p + confidence, kSwap);
      kept += static_cast<std::size_t>(std::isfinite(x) & std::isfinite(y) & std::isfinite(z));
    }
  }
  out.points.resize(kept);
  if (has_rgb) out.colors.resize(kept);
  if (has_confidence) out.confidence.resize(kept);
}

}  // namespace

carve::PointCloud fromOrganisedCloud(const sensor_msgs::PointCloud2& cloud, int stride) {
  if (stride < 1)
    throw carve::Error("fromOrganisedCloud: stride must be >= 1, got " + std::to_string(stride));
  const carve::PointCloudLayout layout = checkCloudMessage(cloud);

  carve::PointCloud out;
  // An empty cloud may claim any size on its other side (width 0, height 2^32-1, no data).
  if (layout.width == 0 || layout.height == 0) return out;
  const std::size_t col_stride = static_cast<std::size_t>(stride);
  const std::size_t row_stride = layout.height > 1 ? col_stride : 1;
  const std::size_t visited = ((layout.width + col_stride - 1) / col_stride) *
                              ((layout.height + row_stride - 1) / row_stride);
  if (layout.swap_bytes) {
    decodeCloud<true>(cloud.data.data(), layout, col_stride, row_stride, visited, out);
  } else {
    decodeCloud<false>(cloud.data.data(), layout, col_stride, row_stride, visited, out);
  }
  return out;
}

}  // namespace carve_ros
