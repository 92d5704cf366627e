#include "carve_ros/core/common/point_cloud_layout.h"

#include <initializer_list>

#include "carve_ros/core/common/error.h"

namespace carve {
namespace {

constexpr bool kHostIsBigEndian = __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__;

// Bytes per element; 0 for a datatype the message format does not define.
std::uint64_t typeSize(std::uint8_t datatype) {
  switch (static_cast<PointFieldType>(datatype)) {
    case PointFieldType::kInt8:
    case PointFieldType::kUint8:
      return 1;
    case PointFieldType::kInt16:
    case PointFieldType::kUint16:
      return 2;
    case PointFieldType::kInt32:
    case PointFieldType::kUint32:
    case PointFieldType::kFloat32:
      return 4;
    case PointFieldType::kFloat64:
      return 8;
  }
  return 0;
}

std::string typeName(std::uint8_t datatype) {
  static const char* kNames[] = {"INT8",  "UINT8",  "INT16",   "UINT16",
                                 "INT32", "UINT32", "FLOAT32", "FLOAT64"};
  if (datatype >= 1 && datatype <= 8) return kNames[datatype - 1];
  return "unknown datatype " + std::to_string(datatype);
}

class FieldFinder {
 public:
  FieldFinder(const PointCloudFields& cloud, std::string what) : cloud_(cloud), what_(what) {}

  // The field called `name`, nullptr when absent; throws when two fields share the name.
  const PointFieldDesc* find(const std::string& name) const {
    const PointFieldDesc* found = nullptr;
    for (const auto& f : cloud_.fields) {
      if (f.name != name) continue;
      if (found) throw Error(what_ + ": field '" + name + "' appears more than once");
      found = &f;
    }
    return found;
  }

  // The offset of a used field of one of `types` after checking it fits a point.
  std::size_t check(const PointFieldDesc& f, std::initializer_list<PointFieldType> types,
                    const char* expected) const {
    bool type_ok = false;
    for (PointFieldType t : types) type_ok = type_ok || f.datatype == static_cast<std::uint8_t>(t);
    if (!type_ok) {
      throw Error(what_ + ": field '" + f.name + "' must be " + expected + ", got " +
                  typeName(f.datatype));
    }
    if (f.count < 1) {
      throw Error(what_ + ": field '" + f.name + "' must have count >= 1, got " +
                  std::to_string(f.count));
    }
    const std::uint64_t end =
        static_cast<std::uint64_t>(f.offset) + typeSize(f.datatype) * std::uint64_t{f.count};
    if (end > cloud_.point_step) {
      throw Error(what_ + ": field '" + f.name + "' offset " + std::to_string(f.offset) + " + " +
                  std::to_string(typeSize(f.datatype)) + "*" + std::to_string(f.count) +
                  " bytes = " + std::to_string(end) + " > point_step " +
                  std::to_string(cloud_.point_step));
    }
    return f.offset;
  }

 private:
  const PointCloudFields& cloud_;
  std::string what_;
};

}  // namespace

PointCloudLayout checkPointCloudLayout(const PointCloudFields& cloud) {
  const std::string what =
      "PointCloud2 " + std::to_string(cloud.width) + "x" + std::to_string(cloud.height);
  if (cloud.point_step == 0) throw Error(what + ": point_step must be > 0, got 0");
  const FieldFinder fields(cloud, what);
  PointCloudLayout layout;
  std::size_t* xyz[3] = {&layout.x, &layout.y, &layout.z};
  const char* names[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    const PointFieldDesc* f = fields.find(names[i]);
    if (!f) throw Error(what + ": field '" + names[i] + "' is missing (x, y, z are needed)");
    *xyz[i] = fields.check(*f, {PointFieldType::kFloat32}, "FLOAT32");
  }
  const PointFieldDesc* rgb = fields.find("rgb");
  if (!rgb) rgb = fields.find("rgba");
  if (rgb) {
    layout.rgb = fields.check(*rgb, {PointFieldType::kFloat32, PointFieldType::kUint32},
                              "FLOAT32 or UINT32");
  }
  if (const PointFieldDesc* conf = fields.find("confidence")) {
    layout.confidence = fields.check(*conf, {PointFieldType::kFloat32}, "FLOAT32");
  }
  const std::uint64_t row_bytes = std::uint64_t{cloud.point_step} * cloud.width;
  if (row_bytes > cloud.row_step) {
    throw Error(what + ": point_step " + std::to_string(cloud.point_step) + " * width " +
                std::to_string(cloud.width) + " = " + std::to_string(row_bytes) + " > row_step " +
                std::to_string(cloud.row_step));
  }
  const std::uint64_t needed = std::uint64_t{cloud.row_step} * cloud.height;
  if (needed > cloud.data_size) {
    throw Error(what + ": data has " + std::to_string(cloud.data_size) +
                " bytes < row_step*height " + std::to_string(needed) + " (row_step " +
                std::to_string(cloud.row_step) + ")");
  }
  layout.width = cloud.width;
  layout.height = cloud.height;
  layout.point_step = cloud.point_step;
  layout.row_step = cloud.row_step;
  layout.swap_bytes = cloud.is_bigendian != kHostIsBigEndian;
  return layout;
}

}  // namespace carve
