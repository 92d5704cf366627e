#include "carve_ros/ros/map_conversions.h"

#include <cmath>
#include <cstring>

#include <sensor_msgs/point_cloud2_iterator.h>

#include "carve_ros/core/common/error.h"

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

carve::mapping::PointCloud fromOrganisedCloud(const sensor_msgs::PointCloud2& cloud, int stride) {
  const sensor_msgs::PointField* fx = nullptr;
  const sensor_msgs::PointField* fy = nullptr;
  const sensor_msgs::PointField* fz = nullptr;
  const sensor_msgs::PointField* frgb = nullptr;
  const sensor_msgs::PointField* fconf = nullptr;
  for (const auto& f : cloud.fields) {
    if (f.name == "x") fx = &f;
    if (f.name == "y") fy = &f;
    if (f.name == "z") fz = &f;
    if (f.name == "rgb" || f.name == "rgba") frgb = &f;
    if (f.name == "confidence") fconf = &f;
  }
  for (const auto* f : {fx, fy, fz}) {
    if (!f || f->datatype != sensor_msgs::PointField::FLOAT32) {
      throw carve::Error("cloud in frame '" + cloud.header.frame_id +
                         "' needs float32 fields x, y, z");
    }
  }
  if (cloud.data.size() < static_cast<std::size_t>(cloud.row_step) * cloud.height) {
    throw carve::Error("cloud data is shorter than row_step x height");
  }
  carve::mapping::PointCloud out;
  out.reserve(cloud.width * cloud.height / (stride * stride) + 1);
  const int row_stride = cloud.height > 1 ? stride : 1;
  for (std::uint32_t v = 0; v < cloud.height; v += row_stride) {
    for (std::uint32_t u = 0; u < cloud.width; u += stride) {
      const std::uint8_t* p = &cloud.data[v * cloud.row_step + u * cloud.point_step];
      float xyz[3];
      std::memcpy(&xyz[0], p + fx->offset, 4);
      std::memcpy(&xyz[1], p + fy->offset, 4);
      std::memcpy(&xyz[2], p + fz->offset, 4);
      if (!std::isfinite(xyz[0]) || !std::isfinite(xyz[1]) || !std::isfinite(xyz[2])) continue;
      out.points.emplace_back(xyz[0], xyz[1], xyz[2]);
      if (frgb) {
        std::uint32_t packed;
        std::memcpy(&packed, p + frgb->offset, 4);
        out.colors.push_back({static_cast<std::uint8_t>((packed >> 16) & 0xff),
                              static_cast<std::uint8_t>((packed >> 8) & 0xff),
                              static_cast<std::uint8_t>(packed & 0xff)});
      }
      if (fconf) {
        float conf;
        std::memcpy(&conf, p + fconf->offset, 4);
        out.confidence.push_back(conf);
      }
    }
  }
  return out;
}

}  // namespace carve_ros
