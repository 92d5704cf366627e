#pragma once

#include <bzlib.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

namespace carve::dataset::test {

// A tiny ROS bag v2.0 writer, enough to exercise the reader on data the test controls: bag
// header, one chunk (uncompressed or bz2) holding connection and message records, then the
// connection records again at the end (as rosbag writes its index). Serialised message helpers
// write the ROS 1 wire format (little-endian).
class BagWriter {
 public:
  using Bytes = std::string;
  static Bytes u32(std::uint32_t v) { return Bytes(reinterpret_cast<const char*>(&v), 4); }
  static Bytes u8(std::uint8_t v) { return Bytes(1, static_cast<char>(v)); }
  static Bytes f64(double v) { return Bytes(reinterpret_cast<const char*>(&v), 8); }
  static Bytes str(const std::string& s) { return u32(s.size()) + s; }
  static Bytes header(std::int64_t stamp_ns, const std::string& frame) {
    return u32(0) + u32(stamp_ns / 1000000000) + u32(stamp_ns % 1000000000) + str(frame);
  }
  static Bytes field(const std::string& name, const Bytes& value) {
    return u32(name.size() + 1 + value.size()) + name + "=" + value;
  }
  static Bytes record(const Bytes& fields, const Bytes& data) {
    return u32(fields.size()) + fields + u32(data.size()) + data;
  }

  void addConnection(std::uint32_t id, const std::string& topic, const std::string& type) {
    connections_[id] = {topic, type};
    chunk_ += connectionRecord(id);
  }
  void addMessage(std::uint32_t id, std::int64_t t_ns, const Bytes& data) {
    const Bytes time = u32(t_ns / 1000000000) + u32(t_ns % 1000000000);
    chunk_ += record(field("op", u8(0x02)) + field("conn", u32(id)) + field("time", time), data);
  }
  // compression "none" or "bz2"; `claimed_size` replaces the chunk header's uncompressed size
  // (a corrupted or crafted bag).
  void write(const std::filesystem::path& file, const std::string& compression = "none",
             std::optional<std::uint32_t> claimed_size = std::nullopt) const {
    std::ofstream out(file, std::ios::binary);
    out << "#ROSBAG V2.0\n";
    Bytes bag_header = field("op", u8(0x03)) + field("index_pos", Bytes(8, '\0')) +
                       field("conn_count", u32(connections_.size())) + field("chunk_count", u32(1));
    out << record(bag_header, Bytes(4096 - bag_header.size() - 8 - 13, ' '));
    Bytes data = chunk_;
    if (compression == "bz2") {
      data.assign(chunk_.size() + chunk_.size() / 100 + 600, '\0');
      unsigned int size = static_cast<unsigned int>(data.size());
      if (BZ2_bzBuffToBuffCompress(data.data(), &size, const_cast<char*>(chunk_.data()),
                                   static_cast<unsigned int>(chunk_.size()), 9, 0, 0) != BZ_OK) {
        throw std::runtime_error("BagWriter: bz2 compression failed");
      }
      data.resize(size);
    }
    const std::uint32_t size = claimed_size.value_or(static_cast<std::uint32_t>(chunk_.size()));
    out << record(
        field("op", u8(0x05)) + field("compression", compression) + field("size", u32(size)), data);
    for (const auto& [id, c] : connections_) out << connectionRecord(id);
  }

  // sensor_msgs/Image with every field given (a message may lie about any of them).
  static Bytes image(std::int64_t t, const std::string& encoding, std::uint32_t width,
                     std::uint32_t height, std::uint32_t step, const Bytes& pixels,
                     bool big_endian = false) {
    return header(t, "camera") + u32(height) + u32(width) + str(encoding) + u8(big_endian ? 1 : 0) +
           u32(step) + str(pixels);
  }

  // sensor_msgs/CameraInfo with the given K (D all zero, R = I, P = [K | 0]).
  static Bytes cameraInfo(std::int64_t t, std::uint32_t width, std::uint32_t height,
                          const double (&K)[9], std::uint32_t d_count = 5) {
    Bytes out = header(t, "camera") + u32(height) + u32(width) + str("plumb_bob") + u32(d_count);
    for (std::uint32_t i = 0; i < d_count; ++i) out += f64(0);
    for (double k : K) out += f64(k);
    for (double r : {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0}) out += f64(r);
    for (double p : {K[0], K[1], K[2], 0.0, K[3], K[4], K[5], 0.0, K[6], K[7], K[8], 0.0}) {
      out += f64(p);
    }
    return out + u32(0) + u32(0) + u32(0) + u32(0) + u32(0) + u32(0) + u8(0);
  }

 private:
  Bytes connectionRecord(std::uint32_t id) const {
    const auto& [topic, type] = connections_.at(id);
    return record(field("op", u8(0x07)) + field("conn", u32(id)) + field("topic", topic),
                  field("topic", topic) + field("type", type) + field("md5sum", "0"));
  }
  std::map<std::uint32_t, std::pair<std::string, std::string>> connections_;
  Bytes chunk_;
};

}  // namespace carve::dataset::test
