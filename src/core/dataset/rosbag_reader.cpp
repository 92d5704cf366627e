#include "internal/rosbag_reader.h"

#include <bzlib.h>
#ifdef CARVE_HAVE_LZ4
#include <lz4frame.h>
#endif

#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>

#include "carve_ros/core/common/error.h"

namespace carve::dataset::internal {
namespace {

constexpr char kMagic[] = "#ROSBAG V2.0\n";
constexpr std::uint8_t kOpMessageData = 0x02;
constexpr std::uint8_t kOpChunk = 0x05;
constexpr std::uint8_t kOpConnection = 0x07;

template <typename T>
T readLe(const std::uint8_t* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));  // bags are little-endian, as is every target we build
  return value;
}

using Fields = std::map<std::string, std::string>;

// A record header: a sequence of (uint32 length, "name=value") fields.
Fields parseFields(const std::uint8_t* p, std::size_t size, const std::string& where) {
  Fields fields;
  std::size_t pos = 0;
  while (pos + 4 <= size) {
    const auto length = readLe<std::uint32_t>(p + pos);
    pos += 4;
    if (length > size - pos) throw Error(where + ": truncated record header field");
    const std::string field(reinterpret_cast<const char*>(p + pos), length);
    pos += length;
    const auto eq = field.find('=');
    if (eq == std::string::npos) throw Error(where + ": record header field without '='");
    fields[field.substr(0, eq)] = field.substr(eq + 1);
  }
  return fields;
}

const std::string& field(const Fields& fields, const std::string& name, const std::string& where) {
  const auto it = fields.find(name);
  if (it == fields.end()) throw Error(where + ": record header lacks field '" + name + "'");
  return it->second;
}

template <typename T>
T fieldValue(const Fields& fields, const std::string& name, const std::string& where) {
  const auto& text = field(fields, name, where);
  if (text.size() != sizeof(T)) {
    throw Error(where + ": field '" + name + "' has " + std::to_string(text.size()) +
                " bytes, expected " + std::to_string(sizeof(T)));
  }
  return readLe<T>(reinterpret_cast<const std::uint8_t*>(text.data()));
}

std::int64_t timeNs(const std::string& bytes) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(bytes.data());
  return static_cast<std::int64_t>(readLe<std::uint32_t>(p)) * 1000000000LL +
         readLe<std::uint32_t>(p + 4);
}

}  // namespace

RosbagReader::RosbagReader(const std::filesystem::path& file) : file_(file) {
  std::ifstream in(file_, std::ios::binary);
  if (!in) throw Error("bag: cannot open " + file_.string());
  char magic[sizeof(kMagic) - 1];
  in.read(magic, sizeof(magic));
  if (!in || std::memcmp(magic, kMagic, sizeof(magic)) != 0) {
    throw Error("bag: " + file_.string() + " is not a ROS bag version 2.0 (bad magic line)");
  }
}

const RosbagReader::Connection* RosbagReader::connection(std::uint32_t id) const {
  for (const auto& c : connections_) {
    if (c.id == id) return &c;
  }
  return nullptr;
}

void RosbagReader::addConnection(const Connection& connection) {
  if (this->connection(connection.id) == nullptr) connections_.push_back(connection);
}

std::vector<std::uint8_t> RosbagReader::loadChunk(const Chunk& chunk) const {
  const std::string where =
      "bag: " + file_.string() + ": chunk at byte " + std::to_string(chunk.data_pos);
  // The sizes come from the file: a corrupted or crafted header can claim up to 4 GiB. The
  // compressed bytes are bounded by the file (scan() checks); the uncompressed size is capped
  // here, and the output grows only as the decompressor actually produces bytes, so a header
  // that lies costs what the data really holds, not what it claims.
  if (chunk.compression != "none" && chunk.uncompressed_size > kMaxChunkBytes) {
    throw Error(where + " claims an uncompressed size of " +
                std::to_string(chunk.uncompressed_size) + " bytes, above the limit of " +
                std::to_string(kMaxChunkBytes) + " (1 GiB)");
  }
  std::ifstream in(file_, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(chunk.data_pos));
  std::vector<std::uint8_t> raw(chunk.data_size);
  in.read(reinterpret_cast<char*>(raw.data()), raw.size());
  if (!in) throw Error(where + ": truncated chunk");
  if (chunk.compression == "none") return raw;
  const std::size_t claimed = chunk.uncompressed_size;
  // Room for one byte more than claimed, so that a stream holding more shows as such. Start at
  // a typical ratio over the compressed size and double while the decompressor needs room.
  const std::size_t capacity = claimed + 1;
  std::vector<std::uint8_t> out(
      std::min(capacity, std::max<std::size_t>(raw.size() * 4, std::size_t{1} << 16)));
  const auto grow = [&](std::size_t used) {
    if (used < out.size()) return true;
    if (out.size() >= capacity) return false;
    out.resize(std::min(capacity, out.size() * 2));
    return true;
  };
  if (chunk.compression == "bz2") {
    bz_stream stream{};
    if (BZ2_bzDecompressInit(&stream, 0, 0) != BZ_OK) {
      throw Error(where + ": cannot initialise bz2 decompression");
    }
    stream.next_in = reinterpret_cast<char*>(raw.data());
    stream.avail_in = static_cast<unsigned int>(raw.size());
    std::size_t produced = 0;
    int rc = BZ_OK;
    while (rc == BZ_OK && grow(produced)) {
      stream.next_out = reinterpret_cast<char*>(out.data() + produced);
      stream.avail_out = static_cast<unsigned int>(out.size() - produced);
      rc = BZ2_bzDecompress(&stream);
      produced = out.size() - stream.avail_out;
      if (rc == BZ_OK && stream.avail_in == 0 && stream.avail_out > 0) break;  // input ended
    }
    BZ2_bzDecompressEnd(&stream);
    if (rc != BZ_STREAM_END || produced != claimed) {
      throw Error(where + ": bz2 chunk failed to decompress (code " + std::to_string(rc) + ", " +
                  (produced > claimed ? "more than" : std::to_string(produced) + " of") + " the " +
                  std::to_string(claimed) + " bytes its header claims)");
    }
    out.resize(produced);
    return out;
  }
#ifdef CARVE_HAVE_LZ4
  if (chunk.compression == "lz4") {
    // roslz4 writes standard LZ4 frames.
    LZ4F_dctx* context = nullptr;
    if (LZ4F_isError(LZ4F_createDecompressionContext(&context, LZ4F_VERSION))) {
      throw Error(where + ": cannot create an lz4 decompression context");
    }
    std::size_t in_pos = 0, out_pos = 0, rc = 1;
    while (rc != 0 && in_pos < raw.size() && grow(out_pos)) {
      std::size_t in_size = raw.size() - in_pos, out_size = out.size() - out_pos;
      rc = LZ4F_decompress(context, out.data() + out_pos, &out_size, raw.data() + in_pos, &in_size,
                           nullptr);
      if (LZ4F_isError(rc)) break;
      in_pos += in_size;
      out_pos += out_size;
    }
    LZ4F_freeDecompressionContext(context);
    if (LZ4F_isError(rc) || out_pos != claimed) {
      throw Error(where + ": lz4 chunk failed to decompress (" +
                  (out_pos > claimed ? "more than" : std::to_string(out_pos) + " of") + " the " +
                  std::to_string(claimed) + " bytes its header claims)");
    }
    out.resize(out_pos);
    return out;
  }
  constexpr const char* kSupported = "none, bz2, lz4";
#else
  constexpr const char* kSupported = "none, bz2 (built without liblz4)";
#endif
  throw Error(where + ": chunk compression '" + chunk.compression +
              "' is not supported (supported: " + kSupported + ")");
}

void RosbagReader::scan(const Visitor& visitor) {
  std::ifstream in(file_, std::ios::binary);
  in.seekg(0, std::ios::end);
  const std::uint64_t file_size = static_cast<std::uint64_t>(in.tellg());
  std::uint64_t pos = sizeof(kMagic) - 1;
  const std::string where = "bag: " + file_.string();
  chunks_.clear();
  while (pos + 4 <= file_size) {
    std::uint8_t len_bytes[4];
    in.seekg(static_cast<std::streamoff>(pos));
    in.read(reinterpret_cast<char*>(len_bytes), 4);
    const auto header_len = readLe<std::uint32_t>(len_bytes);
    if (pos + 8 + header_len > file_size) throw Error(where + ": truncated record");
    std::vector<std::uint8_t> header(header_len);
    in.read(reinterpret_cast<char*>(header.data()), header_len);
    in.read(reinterpret_cast<char*>(len_bytes), 4);
    const auto data_len = readLe<std::uint32_t>(len_bytes);
    const std::uint64_t data_pos = pos + 8 + header_len;
    if (data_pos + data_len > file_size) throw Error(where + ": truncated record data");
    const Fields fields = parseFields(header.data(), header.size(), where);
    const auto op = fieldValue<std::uint8_t>(fields, "op", where);
    if (op == kOpConnection) {
      // Connection records at top level repeat those inside chunks (index section).
      std::vector<std::uint8_t> data(data_len);
      in.read(reinterpret_cast<char*>(data.data()), data_len);
      const Fields info = parseFields(data.data(), data.size(), where);
      addConnection({fieldValue<std::uint32_t>(fields, "conn", where),
                     field(fields, "topic", where), field(info, "type", where)});
    } else if (op == kOpChunk) {
      Chunk chunk{data_pos, data_len, fieldValue<std::uint32_t>(fields, "size", where),
                  field(fields, "compression", where)};
      chunks_.push_back(chunk);
      const auto data = loadChunk(chunk);
      std::size_t p = 0;
      while (p + 4 <= data.size()) {
        const auto h_len = readLe<std::uint32_t>(data.data() + p);
        if (p + 8 + h_len > data.size()) throw Error(where + ": truncated record in chunk");
        const Fields inner = parseFields(data.data() + p + 4, h_len, where);
        const auto d_len = readLe<std::uint32_t>(data.data() + p + 4 + h_len);
        const std::size_t d_pos = p + 8 + h_len;
        if (d_pos + d_len > data.size()) throw Error(where + ": truncated message in chunk");
        const auto inner_op = fieldValue<std::uint8_t>(inner, "op", where);
        if (inner_op == kOpConnection) {
          const Fields info = parseFields(data.data() + d_pos, d_len, where);
          addConnection({fieldValue<std::uint32_t>(inner, "conn", where),
                         field(inner, "topic", where), field(info, "type", where)});
        } else if (inner_op == kOpMessageData) {
          MessageRef ref;
          ref.connection = fieldValue<std::uint32_t>(inner, "conn", where);
          ref.record_time_ns = timeNs(field(inner, "time", where));
          ref.chunk = chunks_.size() - 1;
          ref.offset = d_pos;
          ref.size = d_len;
          visitor(ref, data.data() + d_pos);
        }
        p = d_pos + d_len;
      }
    }
    pos = data_pos + data_len;
  }
}

std::vector<std::uint8_t> RosbagReader::readMessage(const MessageRef& ref) const {
  std::lock_guard<std::mutex> lock(cache_mutex_);
  if (ref.chunk >= chunks_.size()) throw Error("bag: " + file_.string() + ": bad message ref");
  if (cached_chunk_ != ref.chunk) {
    cached_data_ = loadChunk(chunks_[ref.chunk]);
    cached_chunk_ = ref.chunk;
  }
  if (ref.offset + ref.size > cached_data_.size()) {
    throw Error("bag: " + file_.string() + ": message outside its chunk");
  }
  return std::vector<std::uint8_t>(cached_data_.begin() + ref.offset,
                                   cached_data_.begin() + ref.offset + ref.size);
}

}  // namespace carve::dataset::internal
