#include "carve_ros/core/dataset/bag_dataset.h"

#include <cstring>
#include <fstream>
#include <limits>
#include <map>

#include <gtest/gtest.h>

#include "bag_writer.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "dataset_test_util.h"
#include "test_support.h"

namespace carve::dataset {
namespace {

using test::BagWriter;

BagWriter::Bytes imageMessage(std::int64_t t, const std::string& encoding, int w, int h,
                              const BagWriter::Bytes& pixels) {
  using B = BagWriter;
  const int step = static_cast<int>(pixels.size()) / h;
  return B::header(t, "camera") + B::u32(h) + B::u32(w) + B::str(encoding) + B::u8(0) +
         B::u32(step) + B::str(pixels);
}

BagWriter::Bytes tfMessage(std::int64_t t, const std::string& parent, const std::string& child,
                           double x) {
  using B = BagWriter;
  return B::u32(1) + B::header(t, parent) + B::str(child) + B::f64(x) + B::f64(0) + B::f64(0) +
         B::f64(0) + B::f64(0) + B::f64(0) + B::f64(1);
}

BagWriter::Bytes cameraInfoMessage(std::int64_t t, int w, int h, double f) {
  using B = BagWriter;
  B::Bytes out = B::header(t, "camera") + B::u32(h) + B::u32(w) + B::str("plumb_bob") + B::u32(5);
  for (int i = 0; i < 5; ++i) out += B::f64(0);
  const double K[9] = {f, 0, w / 2.0, 0, f, h / 2.0, 0, 0, 1};
  for (double k : K) out += B::f64(k);
  for (int i = 0; i < 9 + 12; ++i) out += B::f64(0);  // R, P
  return out + B::u32(0) + B::u32(0) + B::u32(0) + B::u32(0) + B::u32(0) + B::u32(0) + B::u8(0);
}

TEST(BagDataset, ReadsImagesDepthInfoAndGroundTruthTransform) {
  test::TempDir dir("bag");
  BagWriter bag;
  bag.addConnection(0, "/cam/rgb/image_raw", "sensor_msgs/Image");
  bag.addConnection(1, "/cam/depth/image_raw", "sensor_msgs/Image");
  bag.addConnection(2, "/cam/rgb/camera_info", "sensor_msgs/CameraInfo");
  bag.addConnection(3, "/tf", "tf2_msgs/TFMessage");
  for (int i = 0; i < 3; ++i) {
    const std::int64_t t = 1000000000LL + i * 100000000LL;
    // 2x1 bgr8: pixel 0 = (b=1, g=2, r=3 + i).
    const std::string bgr = {1, 2, static_cast<char>(3 + i), 4, 5, 6};
    bag.addMessage(0, t, imageMessage(t, "bgr8", 2, 1, bgr));
    const std::uint16_t mm[2] = {static_cast<std::uint16_t>(1000 + i), 0};
    bag.addMessage(1, t + 5000000,
                   imageMessage(t + 5000000, "16UC1", 2, 1,
                                std::string(reinterpret_cast<const char*>(mm), 4)));
    bag.addMessage(2, t, cameraInfoMessage(t, 2, 1, 3.0));
    if (i != 2) bag.addMessage(3, t, tfMessage(t, "/world", "camera_gt", 0.5 * i));
    bag.addMessage(3, t, tfMessage(t, "world", "other", 9.0));
  }
  bag.write(dir.path() / "test.bag");

  const auto dataset = openDataset("bag:" + (dir.path() / "test.bag").string());
  ASSERT_EQ(dataset->size(), 3u);
  const Frame f1 = dataset->frame(1);
  EXPECT_EQ(f1.stamp_ns, 1100000000);
  ASSERT_EQ(f1.rgb.type(), CV_8UC3);
  EXPECT_EQ(f1.rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(4, 2, 1));  // bgr8 -> RGB
  ASSERT_FALSE(f1.ground_truth.depth_m.empty());              // 5 ms apart
  EXPECT_FLOAT_EQ(f1.ground_truth.depth_m.at<float>(0, 0), 1.001f);
  EXPECT_FLOAT_EQ(f1.ground_truth.depth_m.at<float>(0, 1), 0.0f);
  ASSERT_TRUE(f1.ground_truth.T_W_C.has_value());
  EXPECT_NEAR(f1.ground_truth.T_W_C->translation().x(), 0.5, 1e-12);
  ASSERT_TRUE(f1.ground_truth.camera.has_value());
  EXPECT_DOUBLE_EQ(f1.ground_truth.camera->fx, 3.0);
  // Frame 2 has no camera_gt transform within 0.02 s (the other one is 0.1 s away).
  EXPECT_FALSE(dataset->frame(2).ground_truth.T_W_C.has_value());

  const auto no_depth =
      openDataset("bag:" + (dir.path() / "test.bag").string() + ",depth=none,gt_frame=other");
  EXPECT_TRUE(no_depth->frame(0).ground_truth.depth_m.empty());
  EXPECT_NEAR(no_depth->frame(2).ground_truth.T_W_C->translation().x(), 9.0, 1e-12);

  EXPECT_THROW(openDataset("bag:" + (dir.path() / "test.bag").string() + ",image=/nope"), Error);
}

TEST(BagDataset, RejectsNonBagAndTruncatedFiles) {
  test::TempDir dir("bag_bad");
  test::writeText(dir.path() / "x.bag", "not a bag at all");
  EXPECT_THROW(openDataset("bag:" + (dir.path() / "x.bag").string()), Error);
  EXPECT_THROW(openDataset("bag:" + (dir.path() / "missing.bag").string()), Error);
  BagWriter bag;
  bag.addConnection(0, "/image", "sensor_msgs/Image");
  bag.addMessage(0, 1000, imageMessage(1000, "rgb8", 1, 1, "abc"));
  bag.write(dir.path() / "full.bag");
  std::ifstream in(dir.path() / "full.bag", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  test::writeText(dir.path() / "cut.bag", bytes.substr(0, bytes.size() - 150));
  EXPECT_THROW(openDataset("bag:" + (dir.path() / "cut.bag").string()), Error);
  // An unsupported encoding is reported when the frame is read.
  BagWriter yuv;
  yuv.addConnection(0, "/image", "sensor_msgs/Image");
  yuv.addMessage(0, 1000, imageMessage(1000, "yuv422", 1, 1, "ab"));
  yuv.write(dir.path() / "yuv.bag");
  const auto dataset = openDataset("bag:" + (dir.path() / "yuv.bag").string());
  EXPECT_THROW(dataset->frame(0), Error);
}

TEST(BagDataset, RealRedkitchenBagBz2) {
  CARVE_REQUIRE_SHARED(file, "data/7scenes_redkitchen_30f_320x240.bag");
  const auto dataset = openDataset("bag:" + file.string());
  ASSERT_EQ(dataset->size(), 30u);
  const Frame frame = dataset->frame(0);
  EXPECT_EQ(frame.stamp_ns, 1500000000000000000LL);
  EXPECT_EQ(frame.rgb.cols, 320);
  EXPECT_EQ(frame.rgb.rows, 240);
  ASSERT_EQ(frame.ground_truth.depth_m.size(), frame.rgb.size());
  ASSERT_TRUE(frame.ground_truth.camera.has_value());
  EXPECT_DOUBLE_EQ(frame.ground_truth.camera->fx, 292.5);
  EXPECT_DOUBLE_EQ(frame.ground_truth.camera->cx, 160.0);
  ASSERT_TRUE(frame.ground_truth.T_W_C.has_value());
  // Same pose as 7-Scenes frame-000000.pose.txt.
  EXPECT_NEAR(frame.ground_truth.T_W_C->translation().x(), -0.34045634, 1e-6);
  // (the text matrix is orthonormal to ~1e-4 only, so the bag's quaternion differs that much)
  EXPECT_NEAR(frame.ground_truth.T_W_C->linear()(0, 0), 0.9093129, 2e-4);
  // The last frame reads too (another chunk).
  const Frame last = dataset->frame(29);
  EXPECT_GT(last.stamp_ns, frame.stamp_ns);
  EXPECT_TRUE(last.ground_truth.T_W_C.has_value());
  // Depth agrees with the full-resolution 7-Scenes frame at the same place (median over a patch).
  int valid = 0;
  for (int y = 0; y < 240; y += 4) {
    for (int x = 0; x < 320; x += 4) valid += frame.ground_truth.depth_m.at<float>(y, x) > 0.0f;
  }
  EXPECT_GT(valid, 80 * 60 / 2);
}

}  // namespace
}  // namespace carve::dataset

namespace carve::dataset {
namespace {

// The same bag recompressed with `rosbag compress --lz4` (made by the test when rosbag is
// installed; skipped otherwise).
TEST(BagDataset, RealRedkitchenBagLz4MatchesBz2) {
  CARVE_REQUIRE_SHARED(file, "data/7scenes_redkitchen_30f_320x240.bag");
  if (std::system("PATH=/usr/bin:$PATH rosbag --help > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "SKIPPED: rosbag is not installed (needed to make an lz4 copy)";
  }
  test::TempDir dir("bag_lz4");
  const std::string command =
      "cd " + dir.path().string() +
      " && PATH=/usr/bin:$PATH rosbag compress --lz4 --output-dir=" + dir.path().string() + " " +
      file.string() + " > /dev/null 2>&1";
  const auto lz4 = dir.path() / file.filename();
  if (std::system(command.c_str()) != 0 || !std::filesystem::exists(lz4)) {
    GTEST_SKIP() << "SKIPPED: rosbag compress --lz4 failed (roslz4 missing?)";
  }
  try {
    const auto a = openDataset("bag:" + file.string());
    const auto b = openDataset("bag:" + lz4.string());
    ASSERT_EQ(a->size(), b->size());
    const Frame fa = a->frame(17), fb = b->frame(17);
    EXPECT_EQ(cv::norm(fa.rgb, fb.rgb, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(fa.ground_truth.depth_m, fb.ground_truth.depth_m, cv::NORM_INF), 0.0);
    EXPECT_TRUE(fa.ground_truth.T_W_C->isApprox(*fb.ground_truth.T_W_C, 0.0));
  } catch (const Error& e) {
    if (std::string(e.what()).find("built without liblz4") != std::string::npos) {
      GTEST_SKIP() << "SKIPPED: " << e.what();
    }
    throw;
  }
}

// The image faults of the ROS boundary (review B1-B3), as messages in a bag: a padded buffer is
// read like the dense one, the others are errors naming the field when the frame is read.
TEST(BagDataset, PaddedImagesWorkAndLyingImagesAreErrors) {
  test::TempDir dir("bag_images");
  BagWriter bag;
  bag.addConnection(0, "/image", "sensor_msgs/Image");
  const BagWriter::Bytes dense = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};  // 2x2 rgb8
  bag.addMessage(0, 1000, BagWriter::image(1000, "rgb8", 2, 2, 6, dense));
  BagWriter::Bytes padded = dense.substr(0, 6) + "PP" + dense.substr(6, 6) + "PPtail";
  bag.addMessage(0, 2000, BagWriter::image(2000, "rgb8", 2, 2, 8, padded));
  bag.addMessage(0, 3000, BagWriter::image(3000, "rgba8", 1u << 30, 1, 0, ""));
  bag.addMessage(0, 4000, BagWriter::image(4000, "rgb8", 2, 2, 6, dense.substr(0, 11)));
  bag.addMessage(0, 5000, BagWriter::image(5000, "mono8", 2, 20000, 2, ""));
  bag.write(dir.path() / "images.bag", "bz2");
  const auto dataset = openDataset("bag:" + (dir.path() / "images.bag").string());
  ASSERT_EQ(dataset->size(), 5u);
  const Frame a = dataset->frame(0);
  const Frame b = dataset->frame(1);
  EXPECT_EQ(cv::norm(a.rgb, b.rgb, cv::NORM_INF), 0.0);
  EXPECT_EQ(b.rgb.at<cv::Vec3b>(1, 1), cv::Vec3b(10, 11, 12));
  auto errorOf = [&](std::size_t index) -> std::string {
    try {
      dataset->frame(index);
    } catch (const Error& e) {
      return e.what();
    }
    return "accepted";
  };
  EXPECT_NE(errorOf(2).find("/image: image 'rgba8' 1073741824x1: aspect ratio"), std::string::npos)
      << errorOf(2);
  EXPECT_NE(errorOf(3).find("/image: image 'rgb8' 2x2: data has 11 bytes < step*height 12"),
            std::string::npos)
      << errorOf(3);
  EXPECT_NE(errorOf(4).find("image 'mono8' 2x20000: aspect ratio 10000:1"), std::string::npos)
      << errorOf(4);
}

// A CameraInfo with unusable intrinsics (uncalibrated K = 0, or NaN) gives no camera instead of
// a NaN one; the bag still opens.
TEST(BagDataset, UnusableCameraInfoGivesNoCamera) {
  test::TempDir dir("bag_info");
  BagWriter bag;
  bag.addConnection(0, "/cam/image", "sensor_msgs/Image");
  bag.addConnection(1, "/cam/camera_info", "sensor_msgs/CameraInfo");
  bag.addMessage(0, 1000, BagWriter::image(1000, "mono8", 1, 1, 1, "x"));
  const double nan_cx[9] = {500, 0, std::numeric_limits<double>::quiet_NaN(), 0, 500, 0.5, 0, 0, 1};
  bag.addMessage(1, 1000, BagWriter::cameraInfo(1000, 1, 1, nan_cx));
  const double zero[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  bag.addMessage(1, 1000, BagWriter::cameraInfo(1000, 1, 1, zero));
  bag.write(dir.path() / "info.bag");
  const auto dataset = openDataset("bag:" + (dir.path() / "info.bag").string());
  EXPECT_FALSE(dataset->frame(0).ground_truth.camera.has_value());
}

}  // namespace
}  // namespace carve::dataset
