// Writes the seed corpora of the fuzz targets (test/fuzz/corpus/<target>/) from the real
// writers where there is one: ROS messages serialized by roscpp, clouds made by
// toOrganisedCloud, camera info by toCameraInfo, bags in the layout rosbag writes (one chunk,
// uncompressed, bz2 and lz4). Run by `scripts/fuzz --write-seeds`; the output is committed.
//   carve_fuzz_make_seeds OUT_DIR [SHARED_DIR]

#include <bzlib.h>
#include <lz4frame.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include <ros/serialization.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/image_encodings.h>
#include <tf2_msgs/TFMessage.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/ros/conversions.h"

namespace fs = std::filesystem;
using Bytes = std::string;

namespace {

template <typename Message>
Bytes serialize(const Message& message) {
  const std::uint32_t size = ros::serialization::serializationLength(message);
  Bytes out(size, '\0');
  ros::serialization::OStream stream(reinterpret_cast<std::uint8_t*>(&out[0]), size);
  ros::serialization::serialize(stream, message);
  return out;
}

void writeFile(const fs::path& path, const Bytes& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + path.string());
  std::cout << path.string() << " (" << bytes.size() << " bytes)\n";
}

std_msgs::Header header(std::uint32_t sec, const std::string& frame) {
  std_msgs::Header h;
  h.stamp = ros::Time(sec, 5000);
  h.frame_id = frame;
  return h;
}

sensor_msgs::Image image(const std::string& encoding, std::uint32_t w, std::uint32_t h,
                         std::uint32_t padding = 0) {
  namespace enc = sensor_msgs::image_encodings;
  sensor_msgs::Image msg;
  msg.header = header(1, "camera");
  msg.width = w;
  msg.height = h;
  msg.encoding = encoding;
  msg.step = w * enc::numChannels(encoding) * (enc::bitDepth(encoding) / 8) + padding;
  msg.data.resize(static_cast<std::size_t>(msg.step) * h);
  for (std::size_t i = 0; i < msg.data.size(); ++i)
    msg.data[i] = static_cast<std::uint8_t>(i * 37 + 11);
  if (encoding == enc::TYPE_32FC1) {
    for (std::size_t i = 0; i + 4 <= msg.data.size(); i += 4) {
      const float z = 0.5f + 0.25f * static_cast<float>(i / 4 % 5);
      std::memcpy(&msg.data[i], &z, 4);
    }
  }
  return msg;
}

carve::geometry::PinholeCamera camera(int w, int h) {
  return carve::geometry::PinholeCamera{5.0, 5.5, w / 2.0, h / 2.0, w, h};
}

// ---- safetensors ----
Bytes safetensors(const std::string& header_json, const Bytes& data) {
  std::uint64_t n = header_json.size();
  Bytes out(reinterpret_cast<const char*>(&n), 8);
  return out + header_json + data;
}

// ---- bags (ROS bag format 2.0, as in test/core/dataset/bag_dataset_test.cpp) ----
Bytes u32(std::uint32_t v) { return Bytes(reinterpret_cast<const char*>(&v), 4); }
Bytes u64(std::uint64_t v) { return Bytes(reinterpret_cast<const char*>(&v), 8); }
Bytes u8(std::uint8_t v) { return Bytes(1, static_cast<char>(v)); }
Bytes field(const std::string& name, const Bytes& value) {
  return u32(static_cast<std::uint32_t>(name.size() + 1 + value.size())) + name + "=" + value;
}
Bytes record(const Bytes& fields, const Bytes& data) {
  return u32(static_cast<std::uint32_t>(fields.size())) + fields +
         u32(static_cast<std::uint32_t>(data.size())) + data;
}
Bytes timeField(std::uint32_t sec, std::uint32_t nsec) { return u32(sec) + u32(nsec); }

struct BagConnection {
  std::uint32_t id;
  std::string topic, type;
};

Bytes connectionRecord(const BagConnection& c) {
  return record(field("op", u8(0x07)) + field("conn", u32(c.id)) + field("topic", c.topic),
                field("topic", c.topic) + field("type", c.type) + field("md5sum", "*"));
}

Bytes compress(const Bytes& raw, const std::string& compression) {
  if (compression == "none") return raw;
  if (compression == "bz2") {
    unsigned int size = static_cast<unsigned int>(raw.size() * 2 + 600);
    Bytes out(size, '\0');
    if (BZ2_bzBuffToBuffCompress(&out[0], &size, const_cast<char*>(raw.data()),
                                 static_cast<unsigned int>(raw.size()), 9, 0, 0) != BZ_OK) {
      throw std::runtime_error("bz2 failed");
    }
    out.resize(size);
    return out;
  }
  Bytes out(LZ4F_compressFrameBound(raw.size(), nullptr), '\0');
  const std::size_t size = LZ4F_compressFrame(&out[0], out.size(), raw.data(), raw.size(), nullptr);
  if (LZ4F_isError(size)) throw std::runtime_error("lz4 failed");
  out.resize(size);
  return out;
}

Bytes bag(const std::string& compression) {
  const std::vector<BagConnection> connections = {
      {0, "/cam/rgb/image_raw", "sensor_msgs/Image"},
      {1, "/cam/depth/image_raw", "sensor_msgs/Image"},
      {2, "/cam/rgb/camera_info", "sensor_msgs/CameraInfo"},
      {3, "/tf", "tf2_msgs/TFMessage"}};
  Bytes chunk;
  for (const auto& c : connections) chunk += connectionRecord(c);
  auto message = [&](std::uint32_t conn, std::uint32_t sec, const Bytes& data) {
    chunk += record(
        field("op", u8(0x02)) + field("conn", u32(conn)) + field("time", timeField(sec, 5000)),
        data);
  };
  for (std::uint32_t i = 0; i < 2; ++i) {
    const std::uint32_t sec = 10 + i;
    auto rgb = image(i == 0 ? "rgb8" : "bgr8", 4, 3);
    rgb.header.stamp = ros::Time(sec, 5000);
    message(0, sec, serialize(rgb));
    auto depth = image(i == 0 ? "16UC1" : "32FC1", 4, 3);
    depth.header.stamp = ros::Time(sec, 5000);
    message(1, sec, serialize(depth));
    auto info = carve_ros::toCameraInfo(camera(4, 3), header(sec, "camera"));
    message(2, sec, serialize(*info));
    tf2_msgs::TFMessage tf;
    geometry_msgs::TransformStamped t;
    t.header = header(sec, "world");
    t.child_frame_id = "camera_gt";
    t.transform.translation.x = 0.5 * i;
    t.transform.rotation.w = 1.0;
    tf.transforms.push_back(t);
    message(3, sec, serialize(tf));
  }
  Bytes out = "#ROSBAG V2.0\n";
  // The bag header record (index position, counts); the reader skips it.
  out += record(field("op", u8(0x03)) + field("index_pos", u64(0)) +
                    field("conn_count", u32(static_cast<std::uint32_t>(connections.size()))) +
                    field("chunk_count", u32(1)),
                Bytes(16, ' '));
  out += record(field("op", u8(0x05)) + field("compression", compression) +
                    field("size", u32(static_cast<std::uint32_t>(chunk.size()))),
                compress(chunk, compression));
  for (const auto& c : connections) out += connectionRecord(c);
  return out;
}

Bytes readFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), {});
}

// compressed_image seeds: a selector byte (the index of the harness's kFormats) + the payload.
Bytes encoded(const std::string& ext, const cv::Mat& image, const std::vector<int>& params = {}) {
  std::vector<std::uint8_t> out;
  if (!cv::imencode(ext, image, out, params)) throw std::runtime_error("imencode " + ext);
  return Bytes(out.begin(), out.end());
}

Bytes depthHeader(std::int32_t format, float a, float b) {
  Bytes out(12, '\0');
  std::memcpy(&out[0], &format, 4);
  std::memcpy(&out[4], &a, 4);
  std::memcpy(&out[8], &b, 4);
  return out;
}

void writeCompressedSeeds(const fs::path& dir) {
  cv::Mat bgr(12, 16, CV_8UC3);
  for (int v = 0; v < bgr.rows; ++v)
    for (int u = 0; u < bgr.cols; ++u)
      bgr.at<cv::Vec3b>(v, u) =
          cv::Vec3b(static_cast<std::uint8_t>(16 * u), static_cast<std::uint8_t>(20 * v),
                    static_cast<std::uint8_t>(8 * (u + v)));
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::Mat bgra;
  cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
  cv::Mat bgr16;
  bgr.convertTo(bgr16, CV_16U, 256.0);
  cv::Mat mm(12, 16, CV_16UC1);
  for (int v = 0; v < mm.rows; ++v)
    for (int u = 0; u < mm.cols; ++u) mm.at<std::uint16_t>(v, u) = (u * v) % 7 ? 500 + 90 * u : 0;
  // Selectors: see kFormats in compressed_image_fuzz.cpp.
  writeFile(dir / "jpeg_bgr8.bin", u8(0) + encoded(".jpg", bgr, {cv::IMWRITE_JPEG_QUALITY, 50}));
  writeFile(dir / "jpeg_progressive.bin",
            u8(0) + encoded(".jpg", bgr, {cv::IMWRITE_JPEG_PROGRESSIVE, 1}));
  writeFile(dir / "jpeg_restart.bin",
            u8(4) + encoded(".jpg", bgr, {cv::IMWRITE_JPEG_RST_INTERVAL, 2}));
  writeFile(dir / "jpeg_mono8.bin", u8(2) + encoded(".jpg", grey));
  writeFile(dir / "png_bgr8.bin", u8(1) + encoded(".png", bgr));
  writeFile(dir / "png_mono8.bin", u8(3) + encoded(".png", grey));
  writeFile(dir / "png_bgra8.bin", u8(5) + encoded(".png", bgra));
  writeFile(dir / "png_bgr16.bin", u8(7) + encoded(".png", bgr16));
  writeFile(dir / "png_depth_16uc1.bin", u8(10) + encoded(".png", mm));
  writeFile(dir / "compressed_depth_16uc1.bin",
            u8(8) + depthHeader(0, 0.0f, 0.0f) + encoded(".png", mm));
  // 32FC1: inverse depth quantised with compressed_depth_image_transport's defaults.
  const float a = 100.0f * 101.0f, b = 1.0f - a / 10.0f;
  cv::Mat inv(12, 16, CV_16UC1);
  for (int v = 0; v < inv.rows; ++v)
    for (int u = 0; u < inv.cols; ++u)
      inv.at<std::uint16_t>(v, u) = static_cast<std::uint16_t>(a / (0.5f + 0.5f * u) + b);
  writeFile(dir / "compressed_depth_32fc1.bin",
            u8(9) + depthHeader(0, a, b) + encoded(".png", inv));
  // A format read from the input (selector 0xFF): "<format>\n<payload>".
  writeFile(dir / "own_format_jpeg.bin",
            u8(0xFF) + "bgr8; jpeg compressed bgr8\n" + encoded(".jpg", bgr));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::cerr << "usage: " << argv[0] << " OUT_DIR [SHARED_DIR]\n";
    return 2;
  }
  const fs::path out = argv[1];
  namespace enc = sensor_msgs::image_encodings;

  for (const std::string& e : {enc::RGB8, enc::BGR8, enc::RGBA8, enc::BGRA8, enc::MONO8,
                               enc::MONO16, enc::TYPE_16UC1, enc::TYPE_32FC1}) {
    writeFile(out / "ros_image" / (e + ".bin"), serialize(image(e, 4, 3)));
  }
  writeFile(out / "ros_image" / "rgb8_padded_step.bin", serialize(image(enc::RGB8, 3, 2, 4)));

  {
    cv::Mat depth(3, 4, CV_32FC1);
    for (int v = 0; v < 3; ++v)
      for (int u = 0; u < 4; ++u) depth.at<float>(v, u) = 1.0f + 0.1f * (u + v);
    depth.at<float>(2, 3) = std::numeric_limits<float>::quiet_NaN();
    cv::Mat rgb(3, 4, CV_8UC3, cv::Scalar(10, 200, 30));
    cv::Mat confidence(3, 4, CV_32FC1, cv::Scalar(2.0f));
    const auto cloud =
        carve_ros::toOrganisedCloud(depth, rgb, confidence, camera(4, 3), header(1, "camera"));
    writeFile(out / "ros_cloud" / "organised_stride1.bin", u8(0) + serialize(*cloud));
    writeFile(out / "ros_cloud" / "organised_stride2.bin", u8(1) + serialize(*cloud));
    const auto plain =
        carve_ros::toOrganisedCloud(depth, cv::Mat(), cv::Mat(), camera(4, 3), header(1, "camera"));
    sensor_msgs::PointCloud2 xyz = *plain;  // unorganised x, y, z only
    xyz.fields.resize(3);
    xyz.height = 1;
    xyz.width = 12;
    xyz.row_step = xyz.point_step * xyz.width;
    writeFile(out / "ros_cloud" / "unorganised_xyz.bin", u8(0) + serialize(xyz));
  }

  writeFile(out / "ros_camera_info" / "plumb_bob.bin",
            serialize(*carve_ros::toCameraInfo(camera(640, 480), header(1, "camera"))));
  {
    auto info = *carve_ros::toCameraInfo(camera(4, 3), header(2, "camera"));
    info.D.clear();
    info.distortion_model = "";
    writeFile(out / "ros_camera_info" / "no_distortion.bin", serialize(info));
  }

  {
    Bytes data(24 + 8 + 4, '\0');
    for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<char>(i);
    writeFile(
        out / "safetensors" / "three_dtypes.safetensors",
        safetensors("{\"__metadata__\":{\"format\":\"pt\"},"
                    "\"a.weight\":{\"dtype\":\"F32\",\"shape\":[2,3],\"data_offsets\":[0,24]},"
                    "\"b\":{\"dtype\":\"F16\",\"shape\":[4],\"data_offsets\":[24,32]},"
                    "\"c\":{\"dtype\":\"BF16\",\"shape\":[1,2],\"data_offsets\":[32,36]}}",
                    data));
    writeFile(
        out / "safetensors" / "empty_tensor.safetensors",
        safetensors("{\"e\":{\"dtype\":\"F32\",\"shape\":[0,5],\"data_offsets\":[0,0]}}  ", ""));
  }

  writeCompressedSeeds(out / "compressed_image");

  if (argc > 2) {
    const fs::path config = fs::path(argv[2]) / "fixtures" / "vggt_tiny" / "config.json";
    if (fs::exists(config)) writeFile(out / "model_config" / "vggt_tiny.json", readFile(config));
  }
  writeFile(out / "model_config" / "defaults.json", "{}");
  writeFile(
      out / "model_config" / "carve_tiny.json",
      "{\"architecture\":\"carve\",\"img_size\":28,\"patch_size\":14,"
      "\"encoder\":{\"embed_dim\":16,\"depth\":1,\"num_heads\":2},"
      "\"aggregator\":{\"embed_dim\":16,\"depth\":2,\"num_heads\":2,\"aa_block_size\":2},"
      "\"camera_head\":{\"dim_in\":32,\"num_heads\":2},"
      "\"depth_head\":{\"intermediate_layer_idx\":[0,1,1,1]},"
      "\"point_head\":{\"intermediate_layer_idx\":[0,0,1,1],\"activation\":\"norm_exp\"},"
      "\"carve\":{\"highres_scale\":2,\"fusion_blocks\":1,\"num_heads\":2,\"gate_init\":0.5}}");

  writeFile(out / "key_mapping" / "rename_ignore.json",
            "{\"rename\":{\"model.\":\"\",\"model.agg.\":\"aggregator.\",\"x\":\"y\"},"
            "\"ignore\":[\"track_head.\",\"extra.\"]}");
  writeFile(out / "key_mapping" / "empty.json", "{}");

  for (const char* compression : {"none", "bz2", "lz4"}) {
    writeFile(out / "bag" / (std::string(compression) + ".bag"), bag(compression));
  }
  return 0;
}
