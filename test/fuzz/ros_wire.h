#pragma once

// Framing check for serialized ROS 1 messages fed to the ROS harnesses. roscpp's deserializer
// resizes a vector to its length prefix before it checks that the bytes are there, so 8 bytes
// claiming a 4-G-element array would make the harness, not the code under test, allocate 4 GB.
// On the wire a message always arrives whole (TCPROS frames it), so an input whose length
// prefixes run past its end is not a message any subscriber can receive: the harness skips it.
// These walkers follow the .msg definitions of the three types field by field.

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace carve::fuzz {

class WireWalker {
 public:
  WireWalker(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  bool skip(std::size_t bytes) {
    if (!ok_ || bytes > size_ - pos_) return ok_ = false;
    pos_ += bytes;
    return true;
  }
  bool u32(std::uint32_t* value = nullptr) {
    if (!ok_ || 4 > size_ - pos_) return ok_ = false;
    std::uint32_t v;
    std::memcpy(&v, data_ + pos_, 4);
    pos_ += 4;
    if (value != nullptr) *value = v;
    return true;
  }
  // A string or a vector of fixed-size elements: uint32 count, then count * element bytes.
  bool array(std::size_t element_bytes) {
    std::uint32_t count = 0;
    if (!u32(&count)) return false;
    return skip(static_cast<std::size_t>(count) * element_bytes);
  }
  bool string() { return array(1); }
  bool header() { return skip(12) && string(); }  // seq, stamp (sec, nsec), frame_id
  bool ok() const { return ok_; }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

// sensor_msgs/Image: header, height, width, encoding, is_bigendian, step, data[].
inline bool imageIsFramed(const std::uint8_t* data, std::size_t size) {
  WireWalker w(data, size);
  return w.header() && w.skip(8) && w.string() && w.skip(1 + 4) && w.array(1);
}

// sensor_msgs/CameraInfo: header, height, width, distortion_model, D[], K[9], R[9], P[12],
// binning_x, binning_y, roi (x_offset, y_offset, height, width, do_rectify).
inline bool cameraInfoIsFramed(const std::uint8_t* data, std::size_t size) {
  WireWalker w(data, size);
  return w.header() && w.skip(8) && w.string() && w.array(8) && w.skip(8 * (9 + 9 + 12)) &&
         w.skip(8) && w.skip(4 * 4 + 1);
}

// sensor_msgs/PointCloud2: header, height, width, fields[] (name, offset, datatype, count),
// is_bigendian, point_step, row_step, data[], is_dense.
inline bool pointCloud2IsFramed(const std::uint8_t* data, std::size_t size) {
  WireWalker w(data, size);
  std::uint32_t fields = 0;
  if (!(w.header() && w.skip(8) && w.u32(&fields))) return false;
  for (std::uint32_t i = 0; i < fields; ++i) {
    if (!(w.string() && w.skip(4 + 1 + 4))) return false;
  }
  return w.skip(1 + 4 + 4) && w.array(1) && w.skip(1);
}

}  // namespace carve::fuzz
