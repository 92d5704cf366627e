#include "internal/ros_messages.h"

#include <cstring>
#include <map>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"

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
  const auto height = cursor.read<std::uint32_t>();
  const auto width = cursor.read<std::uint32_t>();
  out.encoding = cursor.readString();
  const auto big_endian = cursor.read<std::uint8_t>();
  const auto step = cursor.read<std::uint32_t>();
  const auto data_size = cursor.read<std::uint32_t>();
  const std::uint8_t* pixels = cursor.readBytes(data_size);
  // encoding -> (OpenCV type, bytes per pixel)
  static const std::map<std::string, std::pair<int, int>> kEncodings = {
      {"rgb8", {CV_8UC3, 3}},  {"bgr8", {CV_8UC3, 3}},   {"mono8", {CV_8UC1, 1}},
      {"8UC1", {CV_8UC1, 1}},  {"16UC1", {CV_16UC1, 2}}, {"mono16", {CV_16UC1, 2}},
      {"32FC1", {CV_32FC1, 4}}};
  const auto encoding = kEncodings.find(out.encoding);
  if (encoding == kEncodings.end()) {
    throw Error(where + ": image encoding '" + out.encoding +
                "' is not supported (supported: rgb8, bgr8, mono8, 16UC1, 32FC1)");
  }
  const auto [type, bytes_per_pixel] = encoding->second;
  if (big_endian && bytes_per_pixel > 1) throw Error(where + ": big-endian images unsupported");
  if (step < width * bytes_per_pixel || static_cast<std::uint64_t>(step) * height > data_size) {
    throw Error(where + ": image " + std::to_string(width) + "x" + std::to_string(height) + " " +
                out.encoding + " with step " + std::to_string(step) + " does not fit " +
                std::to_string(data_size) + " bytes");
  }
  const cv::Mat view(static_cast<int>(height), static_cast<int>(width), type,
                     const_cast<std::uint8_t*>(pixels), step);
  if (out.encoding == "bgr8") {
    cv::cvtColor(view, out.image, cv::COLOR_BGR2RGB);
  } else {
    out.image = view.clone();
  }
  return out;
}

RosCameraInfo decodeCameraInfo(const std::uint8_t* data, std::size_t size,
                               const std::string& where) {
  Cursor cursor(data, size, where);
  RosCameraInfo info;
  info.header = cursor.readHeader();
  info.height = static_cast<int>(cursor.read<std::uint32_t>());
  info.width = static_cast<int>(cursor.read<std::uint32_t>());
  cursor.readString();  // distortion_model
  const auto d_count = cursor.read<std::uint32_t>();
  cursor.readBytes(static_cast<std::size_t>(d_count) * 8);
  for (double& k : info.K) k = cursor.read<double>();
  return info;  // R, P, binning, roi are not needed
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
