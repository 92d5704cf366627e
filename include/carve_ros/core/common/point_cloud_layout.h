#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace carve {

// sensor_msgs/PointField datatypes (same numbers as the message constants).
enum class PointFieldType : std::uint8_t {
  kInt8 = 1,
  kUint8 = 2,
  kInt16 = 3,
  kUint16 = 4,
  kInt32 = 5,
  kUint32 = 6,
  kFloat32 = 7,
  kFloat64 = 8,
};

// One sensor_msgs/PointField without ROS types.
struct PointFieldDesc {
  std::string name;
  std::uint32_t offset = 0;
  std::uint8_t datatype = 0;  // a PointFieldType, or anything a message claims
  std::uint32_t count = 0;
};

// The fields of a sensor_msgs/PointCloud2 without ROS types: what a message claims about
// itself. `data_size` is the number of bytes actually present.
struct PointCloudFields {
  std::vector<PointFieldDesc> fields;
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::uint32_t point_step = 0;
  std::uint32_t row_step = 0;
  bool is_bigendian = false;
  std::size_t data_size = 0;
};

// A cloud's layout once checked: every point the rows hold lies inside the data.
struct PointCloudLayout {
  std::size_t width = 0;
  std::size_t height = 0;
  std::size_t point_step = 0;
  std::size_t row_step = 0;
  // Byte offsets within a point of float32 x, y, z.
  std::size_t x = 0;
  std::size_t y = 0;
  std::size_t z = 0;
  // Of the packed colour 0x00RRGGBB ("rgb", else "rgba"; FLOAT32 or UINT32), when present.
  std::optional<std::size_t> rgb;
  // Of the float32 "confidence", when present.
  std::optional<std::size_t> confidence;
  bool swap_bytes = false;  // the data is in the other byte order than this host

  // Byte offset of point (u, v) in the data; u < width and v < height stay in bounds.
  std::size_t pointOffset(std::size_t u, std::size_t v) const {
    return v * row_step + u * point_step;
  }
};

// Checks a PointCloud2 field by field before any of its data is touched, all in 64 bit:
// - x, y and z present, FLOAT32, count >= 1; optional rgb/rgba (FLOAT32 or UINT32) and
//   confidence (FLOAT32) are used when present and must be valid the same way (a colour or
//   confidence field that lies about its type or offset rejects the cloud rather than being
//   read wrong); a name used twice is rejected; other fields are ignored;
// - every used field's offset + size * count <= point_step, point_step > 0;
// - point_step * width <= row_step, row_step * height <= data_size (longer data is fine).
// A big-endian cloud is accepted and marked for swapping. An empty cloud (width or height 0)
// is valid and has no points, whatever its other side claims (do not loop over that side).
// Throws carve::Error naming the field, what was expected and what came, e.g.
// "PointCloud2 100000x1: point_step 32 * width 100000 = 3200000 > row_step 0".
PointCloudLayout checkPointCloudLayout(const PointCloudFields& cloud);

}  // namespace carve
