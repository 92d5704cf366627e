#include "carve_ros/core/dataset/tum_dataset.h"

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "dataset_test_util.h"

namespace carve::dataset {
namespace {

// rgb at t = 1.00, 1.10, 1.20, 1.30; depth offset by +0.005 s, +0.019 s, +0.021 s (too far),
// and an equidistant pair around 1.30; poses at 1.00 (exact), 1.115 (0.015 away), none near
// 1.20 (nearest 1.23 is 0.03 away), and two around 1.30 (1.29 vs 1.305: 1.305 is nearer).
class TumDatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto& d = dir_.path();
    std::filesystem::create_directories(d / "rgb");
    std::filesystem::create_directories(d / "depth");
    for (int i = 0; i < 4; ++i) test::writeColour(d / "rgb" / (std::to_string(i) + ".png"), i);
    for (const char* name : {"a", "b", "c", "d", "e"}) {
      cv::Mat depth(6, 8, CV_16UC1, cv::Scalar(name[0] == 'e' ? 10000 : 5000));
      depth.at<std::uint16_t>(0, 0) = 0;
      cv::imwrite((d / "depth" / (std::string(name) + ".png")).string(), depth);
    }
    test::writeText(d / "rgb.txt",
                    "# color images\n# file: 'x.bag'\n# timestamp filename\n"
                    "1.10 rgb/1.png\n1.00 rgb/0.png\n1.20 rgb/2.png\n1.30 rgb/3.png\n");
    test::writeText(d / "depth.txt",
                    "# depth maps\n1.005 depth/a.png\n1.119 depth/b.png\n1.221 depth/c.png\n"
                    "1.29 depth/d.png\n1.31 depth/e.png\n");
    test::writeText(d / "groundtruth.txt",
                    "# timestamp tx ty tz qx qy qz qw\n"
                    "1.00 1 2 3 0 0 0 1\n"
                    "1.115 4 5 6 0 0 0.7071068 0.7071068\n"
                    "1.23 7 8 9 0 0 0 1\n"
                    "1.29 10 0 0 0 0 0 1\n"
                    "1.305 11 0 0 0 0 0 1\n");
  }
  test::TempDir dir_{"tum"};
};

TEST_F(TumDatasetTest, AssociatesDepthAndPoseByNearestStampWithinTolerance) {
  TumDataset::Config config;
  config.directory = dir_.path();
  TumDataset dataset(config);
  ASSERT_EQ(dataset.size(), 4u);
  EXPECT_EQ(dataset.frame(0).stamp_ns, 1000000000);  // sorted by stamp
  EXPECT_EQ(dataset.frame(0).name, "0.png");

  const Frame f0 = dataset.frame(0);
  ASSERT_FALSE(f0.ground_truth.depth_m.empty());
  EXPECT_FLOAT_EQ(f0.ground_truth.depth_m.at<float>(1, 1), 1.0f);  // 5000 / 5000
  EXPECT_FLOAT_EQ(f0.ground_truth.depth_m.at<float>(0, 0), 0.0f);
  ASSERT_TRUE(f0.ground_truth.T_W_C.has_value());
  EXPECT_TRUE(f0.ground_truth.T_W_C->translation().isApprox(Eigen::Vector3d(1, 2, 3)));

  const Frame f1 = dataset.frame(1);
  EXPECT_FALSE(f1.ground_truth.depth_m.empty());  // 0.019 s away: within 0.02
  ASSERT_TRUE(f1.ground_truth.T_W_C.has_value());
  // qz = qw = 1/sqrt(2): 90 degrees about z, so x -> y.
  EXPECT_NEAR((f1.ground_truth.T_W_C->linear() * Eigen::Vector3d::UnitX()).y(), 1.0, 1e-6);

  const Frame f2 = dataset.frame(2);
  EXPECT_TRUE(f2.ground_truth.depth_m.empty());     // 0.021 s: too far
  EXPECT_FALSE(f2.ground_truth.T_W_C.has_value());  // 0.03 s: too far

  const Frame f3 = dataset.frame(3);
  // Depth 1.29 and 1.31 are equidistant: the earlier one wins.
  EXPECT_FLOAT_EQ(f3.ground_truth.depth_m.at<float>(1, 1), 1.0f);
  EXPECT_NEAR(f3.ground_truth.T_W_C->translation().x(), 11.0, 1e-12);

  ASSERT_TRUE(f0.ground_truth.camera.has_value());
  EXPECT_DOUBLE_EQ(f0.ground_truth.camera->fx, 525.0);
  EXPECT_DOUBLE_EQ(f0.ground_truth.camera->cy, 239.5);
}

TEST_F(TumDatasetTest, CalibrationFileAndPresetsOverrideDefaultIntrinsics) {
  TumDataset::Config config;
  config.directory = dir_.path();
  config.camera = tumCameraPreset("fr3");
  EXPECT_DOUBLE_EQ(TumDataset(config).frame(0).ground_truth.camera->fx, 535.4);
  test::writeText(dir_.path() / "calibration.txt", "500 501 300 200 0 0 0 0 0\n");
  const auto camera = TumDataset(config).frame(0).ground_truth.camera;
  EXPECT_DOUBLE_EQ(camera->fx, 500.0);
  EXPECT_DOUBLE_EQ(camera->fy, 501.0);
  EXPECT_DOUBLE_EQ(camera->cy, 200.0);
  EXPECT_THROW(tumCameraPreset("fr9"), Error);
}

TEST_F(TumDatasetTest, MalformedListsThrowNamingTheFile) {
  test::writeText(dir_.path() / "groundtruth.txt", "1.0 1 2 3\n");
  TumDataset::Config config;
  config.directory = dir_.path();
  try {
    TumDataset dataset(config);
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("groundtruth.txt line 1"), std::string::npos) << e.what();
  }
  test::writeText(dir_.path() / "groundtruth.txt", "1.0 1 2 x 0 0 0 1\n");
  EXPECT_THROW(TumDataset{config}, Error);
  std::filesystem::remove(dir_.path() / "rgb.txt");
  EXPECT_THROW(TumDataset{config}, Error);
}

TEST_F(TumDatasetTest, WorksWithoutDepthAndGroundTruth) {
  std::filesystem::remove(dir_.path() / "depth.txt");
  std::filesystem::remove(dir_.path() / "groundtruth.txt");
  TumDataset::Config config;
  config.directory = dir_.path();
  TumDataset dataset(config);
  EXPECT_EQ(dataset.size(), 4u);
  EXPECT_TRUE(dataset.frame(0).ground_truth.depth_m.empty());
  EXPECT_FALSE(dataset.frame(0).ground_truth.T_W_C.has_value());
}

}  // namespace
}  // namespace carve::dataset
