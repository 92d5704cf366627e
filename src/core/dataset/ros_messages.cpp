#include "internal/ros_messages.h"

#include <algorithm>
#include <cstdint>
#include <cstring>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/camera_intrinsics.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/image_layout.h"
#include "carve_ros/core/common/image_rows.h"

namespace carve::dataset::internal {
namespace {

// Bounds-checked little-endian cursor over a serialised message.
class Cursor {
 public:
  Cursor(const std::uint8_t* data, std::size_t size, const std::string& where)
      : data_(data), size_(size), where_(where) {}

  template <typename T>
  T read() {
    need(sizeof(T));
    T value;
    std::memcpy(&value, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }
  std::string readString() {
    const auto length = read<std::uint32_t>();
    need(length);
    std::string text(reinterpret_cast<const char*>(data_ + pos_), length);
    pos_ += length;
    return text;
  }
  const std::uint8_t* readBytes(std::size_t count) {
    need(count);
    const std::uint8_t* p = data_ + pos_;
    pos_ += count;
    return p;
  }
  RosHeader readHeader() {
    RosHeader header;
    read<std::uint32_t>();  // seq
    const auto sec = read<std::uint32_t>();
    const auto nsec = read<std::uint32_t>();
    header.stamp_ns = static_cast<std::int64_t>(sec) * 1000000000LL + nsec;
    header.frame_id = readString();
    if (!header.frame_id.empty() && header.frame_id[0] == '/') header.frame_id.erase(0, 1);
    return header;
  }

 private:
  void need(std::size_t count) const {
    if (count > size_ - pos_) {
      throw Error(where_ + ": message truncated (needs " + std::to_string(pos_ + count) +
                  " bytes, has " + std::to_string(size_) + ")");
    }
  }
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  std::string where_;
};

}  // namespace

RosHeader decodeHeaderOnly(const std::uint8_t* data, std::size_t size, const std::string& where) {
  Cursor cursor(data, size, where);
  return cursor.readHeader();
}

RosImage decodeImage(const std::vector<std::uint8_t>& bytes, const std::string& where) {
  Cursor cursor(bytes.data(), bytes.size(), where);
  RosImage out;
  out.header = cursor.readHeader();
  RawImageFields fields;
  fields.height = cursor.read<std::uint32_t>();
  fields.width = cursor.read<std::uint32_t>();
  fields.encoding = cursor.readString();
  fields.is_bigendian = cursor.read<std::uint8_t>() != 0;
  fields.step = cursor.read<std::uint32_t>();
  fields.data_size = cursor.read<std::uint32_t>();
  const std::uint8_t* pixels = cursor.readBytes(fields.data_size);
  out.encoding = fields.encoding;
  ImageLayout layout;
  try {
    layout = checkImageLayout(fields, ImageUse::kAny);
  } catch (const Error& e) {
    throw Error(where + ": " + e.what());
  }
  // Colour conversions read the message's rows in place; the rest is copied out of them.
  const auto rows = [&] { return imageRowsView(layout, pixels, fields.data_size); };
  if (layout.encoding == "bgr8") {
    cv::cvtColor(rows(), out.image, cv::COLOR_BGR2RGB);
  } else if (layout.encoding == "rgba8") {
    cv::cvtColor(rows(), out.image, cv::COLOR_RGBA2RGB);
  } else if (layout.encoding == "bgra8") {
    cv::cvtColor(rows(), out.image, cv::COLOR_BGRA2RGB);
  } else {
    out.image = copyImageRows(layout, pixels, fields.data_size);
  }
  return out;
}

RosCameraInfo decodeCameraInfo(const std::uint8_t* data, std::size_t size,
                               const std::string& where) {
  Cursor cursor(data, size, where);
  RosCameraInfo info;
  info.header = cursor.readHeader();
  CameraInfoFields fields;
  fields.height = cursor.read<std::uint32_t>();
  fields.width = cursor.read<std::uint32_t>();
  fields.distortion_model = cursor.readString();
  const auto d_count = cursor.read<std::uint32_t>();
  const std::size_t d_bytes = static_cast<std::size_t>(d_count) * sizeof(double);
  const std::uint8_t* d = cursor.readBytes(d_bytes);  // checks the count before allocating
  fields.D.resize(d_count);
  if (d_bytes > 0) std::memcpy(fields.D.data(), d, d_bytes);
  for (double& k : fields.K) k = cursor.read<double>();
  for (int i = 0; i < 9; ++i) cursor.read<double>();  // R
  for (double& p : fields.P) p = cursor.read<double>();
  // binning and roi are not needed
  info.width = static_cast<int>(std::min<std::uint32_t>(fields.width, INT32_MAX));
  info.height = static_cast<int>(std::min<std::uint32_t>(fields.height, INT32_MAX));
  info.intrinsics_problem = cameraIntrinsicsProblem(fields);
  if (info.intrinsics_problem.empty()) {
    std::copy(fields.K.begin(), fields.K.end(), info.K);
  } else {
    info.intrinsics_problem = where + ": camera_info: " + info.intrinsics_problem;
  }
  return info;
}

std::vector<RosTransform> decodeTfMessage(const std::uint8_t* data, std::size_t size,
                                          const std::string& where) {
  Cursor cursor(data, size, where);
  const auto count = cursor.read<std::uint32_t>();
  std::vector<RosTransform> transforms;
  for (std::uint32_t i = 0; i < count; ++i) {
    RosTransform t;
    t.header = cursor.readHeader();
    t.child_frame_id = cursor.readString();
    if (!t.child_frame_id.empty() && t.child_frame_id[0] == '/') t.child_frame_id.erase(0, 1);
    double v[7];
    for (double& x : v) x = cursor.read<double>();
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // wire order x y z w
    t.T_parent_child.linear() = q.normalized().toRotationMatrix();
    t.T_parent_child.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
    transforms.push_back(t);
  }
  return transforms;
}

}  // namespace carve::dataset::internal
