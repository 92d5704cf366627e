#include "carve_ros/core/dataset/seven_scenes_dataset.h"

#include <cmath>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "dataset_test_util.h"
#include "test_support.h"

namespace carve::dataset {
namespace {

void writeFrame(const std::filesystem::path& dir, int n, double tx) {
  char stem[32];
  std::snprintf(stem, sizeof(stem), "frame-%06d", n);
  test::writeColour(dir / (std::string(stem) + ".color.jpg"), 128);
  cv::Mat depth(6, 8, CV_16UC1, cv::Scalar(1500));
  depth.at<std::uint16_t>(0, 0) = 0;
  depth.at<std::uint16_t>(0, 1) = 65535;
  cv::imwrite((dir / (std::string(stem) + ".depth.png")).string(), depth);
  test::writeText(dir / (std::string(stem) + ".pose.txt"),
                  "0 -1 0 " + std::to_string(tx) + "\n1 0 0 2\n0 0 1 3\n0 0 0 1\n");
}

TEST(SevenScenesDataset, ReadsDepthPoseAndIntrinsicsInFrameOrder) {
  test::TempDir dir("7scenes");
  writeFrame(dir.path(), 10, 1.0);
  writeFrame(dir.path(), 2, 0.5);
  test::writeText(dir.path() / "camera-intrinsics.txt", "585 0 320\n0 585 240\n0 0 1\n");
  SevenScenesDataset::Config config;
  config.directory = dir.path();
  SevenScenesDataset dataset(config);
  ASSERT_EQ(dataset.size(), 2u);
  const Frame first = dataset.frame(0);
  EXPECT_EQ(first.name, "frame-000002.color.jpg");
  EXPECT_EQ(first.stamp_ns, std::llround(2e9 / 30.0));
  const Frame frame = dataset.frame(1);
  ASSERT_FALSE(frame.ground_truth.depth_m.empty());
  EXPECT_EQ(frame.ground_truth.depth_m.type(), CV_32FC1);
  EXPECT_FLOAT_EQ(frame.ground_truth.depth_m.at<float>(0, 0), 0.0f);  // 0 invalid
  EXPECT_FLOAT_EQ(frame.ground_truth.depth_m.at<float>(0, 1), 0.0f);  // 65535 invalid
  EXPECT_FLOAT_EQ(frame.ground_truth.depth_m.at<float>(3, 3), 1.5f);  // mm -> m
  ASSERT_TRUE(frame.ground_truth.T_W_C.has_value());
  EXPECT_NEAR(frame.ground_truth.T_W_C->translation().x(), 1.0, 1e-9);
  EXPECT_NEAR(frame.ground_truth.T_W_C->linear()(0, 1), -1.0, 1e-9);
  // Camera-to-world: the camera's x axis maps to world y.
  EXPECT_NEAR((frame.ground_truth.T_W_C->linear() * Eigen::Vector3d::UnitX()).y(), 1.0, 1e-9);
  ASSERT_TRUE(frame.ground_truth.camera.has_value());
  EXPECT_DOUBLE_EQ(frame.ground_truth.camera->fx, 585.0);
  EXPECT_EQ(frame.ground_truth.camera->width, 8);
}

TEST(SevenScenesDataset, InfinitePoseMeansNoPose) {
  test::TempDir dir("7scenes_inf");
  writeFrame(dir.path(), 0, 0.0);
  test::writeText(dir.path() / "frame-000000.pose.txt",
                  "inf inf inf inf\ninf inf inf inf\ninf inf inf inf\n0 0 0 1\n");
  SevenScenesDataset::Config config;
  config.directory = dir.path();
  EXPECT_FALSE(SevenScenesDataset(config).frame(0).ground_truth.T_W_C.has_value());
}

TEST(SevenScenesDataset, MalformedPoseThrowsNamingTheFile) {
  test::TempDir dir("7scenes_bad");
  writeFrame(dir.path(), 0, 0.0);
  test::writeText(dir.path() / "frame-000000.pose.txt", "1 0 0\n");
  SevenScenesDataset::Config config;
  config.directory = dir.path();
  SevenScenesDataset dataset(config);
  try {
    dataset.frame(0);
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame-000000.pose.txt"), std::string::npos);
  }
}

TEST(SevenScenesDataset, RealRedkitchen) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  SevenScenesDataset::Config config;
  config.directory = dir;
  SevenScenesDataset dataset(config);
  EXPECT_EQ(dataset.size(), 300u);
  const Frame frame = dataset.frame(0);
  EXPECT_EQ(frame.rgb.cols, 640);
  EXPECT_EQ(frame.rgb.rows, 480);
  EXPECT_EQ(frame.ground_truth.depth_m.size(), frame.rgb.size());
  ASSERT_TRUE(frame.ground_truth.T_W_C.has_value());
  // frame-000000.pose.txt: translation (-0.3405, 0.0165, 0.2966).
  EXPECT_NEAR(frame.ground_truth.T_W_C->translation().x(), -0.34045634, 1e-6);
  EXPECT_DOUBLE_EQ(frame.ground_truth.camera->fx, 585.0);
  int valid = 0;
  for (int y = 0; y < 480; y += 8) {
    for (int x = 0; x < 640; x += 8) valid += frame.ground_truth.depth_m.at<float>(y, x) > 0.0f;
  }
  EXPECT_GT(valid, 80 * 60 / 2);  // a kitchen, mostly in range
}

}  // namespace
}  // namespace carve::dataset
