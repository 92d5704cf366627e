#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <mutex>
#include <string>
#include <vector>

namespace carve::dataset::internal {

// A minimal, ROS-free reader of ROS bag format 2.0: record headers, chunks (compression none,
// bz2, or lz4 when built with liblz4), connection and message-data records. Index records are
// not needed: scan() reads every chunk once; readMessage() re-reads one message later (the
// last chunk is cached).
class RosbagReader {
 public:
  // The largest uncompressed chunk accepted (1 GiB; rosbag's default chunk is 768 KiB, and a
  // chunk holds at least one message, so this is the largest message too). A chunk header
  // claiming more is an error naming the chunk, and decompression output grows only as data
  // comes, so a corrupted size field cannot make the reader allocate what it claims.
  static constexpr std::uint32_t kMaxChunkBytes = std::uint32_t{1} << 30;

  struct Connection {
    std::uint32_t id = 0;
    std::string topic;
    std::string type;  // "sensor_msgs/Image"
  };
  // Where a message lives, so it can be read again without keeping its bytes.
  struct MessageRef {
    std::uint32_t connection = 0;
    std::int64_t record_time_ns = 0;
    std::size_t chunk = 0;   // index into chunks_
    std::size_t offset = 0;  // of the message data within the uncompressed chunk
    std::size_t size = 0;
  };
  // Called for every message in file order, with its bytes (valid during the call only).
  using Visitor = std::function<void(const MessageRef&, const std::uint8_t* data)>;

  explicit RosbagReader(const std::filesystem::path& file);

  // Scans the whole bag; connections() is complete afterwards.
  void scan(const Visitor& visitor);
  const std::vector<Connection>& connections() const { return connections_; }
  const Connection* connection(std::uint32_t id) const;
  std::vector<std::uint8_t> readMessage(const MessageRef& ref) const;
  const std::filesystem::path& file() const { return file_; }

 private:
  struct Chunk {
    std::uint64_t data_pos = 0;
    std::uint32_t data_size = 0;
    std::uint32_t uncompressed_size = 0;
    std::string compression;
  };
  std::vector<std::uint8_t> loadChunk(const Chunk& chunk) const;
  void addConnection(const Connection& connection);

  std::filesystem::path file_;
  std::vector<Connection> connections_;
  std::vector<Chunk> chunks_;
  mutable std::mutex cache_mutex_;
  mutable std::size_t cached_chunk_ = static_cast<std::size_t>(-1);
  mutable std::vector<std::uint8_t> cached_data_;
};

}  // namespace carve::dataset::internal
