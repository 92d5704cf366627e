#pragma once

#include <nav_msgs/OccupancyGrid.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Header.h>
#include <visualization_msgs/MarkerArray.h>

#include "carve_ros/core/common/point_cloud.h"
#include "carve_ros/core/common/point_cloud_layout.h"
#include "carve_ros/core/mapping/map_serialization.h"
#include "carve_ros/core/mapping/occupied_voxels.h"
#include "carve_ros/core/mapping/projected_map.h"

// octomap_msgs/Octomap when it was found at build time, else our identical carve_ros/Octomap.
#ifdef CARVE_HAVE_OCTOMAP_MSGS
#include <octomap_msgs/Octomap.h>
namespace carve_ros {
using OctomapMsg = octomap_msgs::Octomap;
}
#else
#include "carve_ros/Octomap.h"
namespace carve_ros {
using OctomapMsg = carve_ros::Octomap;
}
#endif

// Conversions between the mapping core and ROS messages, testable without a master.
namespace carve_ros {

OctomapMsg toOctomapMsg(const carve::mapping::OctomapMessageData& data,
                        const std_msgs::Header& header);

// One CUBE_LIST marker per tree depth (octomap_server's occupied_cells_vis_array), coloured by
// height (or by voxel colour for a ColorOcTree); depths without voxels get a DELETE marker.
visualization_msgs::MarkerArray toMarkerArray(const carve::mapping::OccupiedVoxels& voxels,
                                              const std_msgs::Header& header);

// Unorganised XYZ cloud of the occupied voxel centres (octomap_point_cloud_centers).
sensor_msgs::PointCloud2 toCentersCloud(const carve::mapping::OccupiedVoxels& voxels,
                                        const std_msgs::Header& header);

nav_msgs::OccupancyGrid toOccupancyGrid(const carve::mapping::OccupancyGrid2D& grid,
                                        const std_msgs::Header& header);

// The cloud message's layout, checked field by field before its data is touched
// (carve::checkPointCloudLayout, 64-bit sizes). Throws carve::Error naming the field.
carve::PointCloudLayout checkCloudMessage(const sensor_msgs::PointCloud2& cloud);

// An (organised or not) PointCloud2 with float32 x, y, z and optional rgb / rgba (FLOAT32 or
// UINT32 packed 0x00RRGGBB) and confidence (FLOAT32) fields -> core cloud (non-finite points
// skipped, every stride-th column, and row when height > 1). The message is checked before its
// data is read (carve::checkPointCloudLayout: fields within point_step, point_step * width <=
// row_step, row_step * height <= data size, all in 64 bit); big-endian clouds are swapped.
// Read through row pointers, without an allocation or a branch per point. Throws only
// carve::Error, naming the field, for any bad message or a stride < 1.
carve::PointCloud fromOrganisedCloud(const sensor_msgs::PointCloud2& cloud, int stride);

}  // namespace carve_ros
