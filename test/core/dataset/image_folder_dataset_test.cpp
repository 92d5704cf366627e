#include "carve_ros/core/dataset/image_folder_dataset.h"

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "dataset_test_util.h"

namespace carve::dataset {
namespace {

TEST(ImageFolderDataset, SortsImagesSkipsOthersAndStampsByFps) {
  test::TempDir dir("images");
  test::writeColour(dir.path() / "b.png", 200);
  test::writeColour(dir.path() / "a.jpg", 100);
  test::writeColour(dir.path() / "c.JPEG", 50);
  test::writeText(dir.path() / "notes.txt", "not an image");
  ImageFolderDataset::Config config;
  config.directory = dir.path();
  config.fps = 10.0;
  ImageFolderDataset dataset(config);
  ASSERT_EQ(dataset.size(), 3u);
  EXPECT_EQ(dataset.frame(0).name, "a.jpg");
  EXPECT_EQ(dataset.frame(1).name, "b.png");
  EXPECT_EQ(dataset.frame(2).name, "c.JPEG");
  const Frame frame = dataset.frame(1);
  EXPECT_EQ(frame.stamp_ns, 100000000);  // 1 / 10 Hz
  ASSERT_EQ(frame.rgb.type(), CV_8UC3);
  EXPECT_EQ(frame.rgb.at<cv::Vec3b>(0, 0)[0], 200);  // red first: RGB order
  EXPECT_EQ(frame.rgb.at<cv::Vec3b>(0, 0)[2], 10);
  EXPECT_FALSE(frame.ground_truth.camera.has_value());
  EXPECT_THROW(dataset.frame(3), Error);
}

TEST(ImageFolderDataset, ReadsIntrinsicsFileOrExplicitCamera) {
  test::TempDir dir("images_k");
  test::writeColour(dir.path() / "0.png", 1, 16, 12);
  test::writeText(dir.path() / "intrinsics.txt", "100 0 8\n0 110 6\n0 0 1\n");
  ImageFolderDataset::Config config;
  config.directory = dir.path();
  {
    const auto camera = ImageFolderDataset(config).frame(0).ground_truth.camera;
    ASSERT_TRUE(camera.has_value());
    EXPECT_DOUBLE_EQ(camera->fx, 100.0);
    EXPECT_DOUBLE_EQ(camera->fy, 110.0);
    EXPECT_DOUBLE_EQ(camera->cx, 8.0);
    EXPECT_DOUBLE_EQ(camera->cy, 6.0);
    EXPECT_EQ(camera->width, 16);
    EXPECT_EQ(camera->height, 12);
  }
  config.camera = geometry::PinholeCamera{50, 50, 7, 5, 0, 0};
  EXPECT_DOUBLE_EQ(ImageFolderDataset(config).frame(0).ground_truth.camera->fx, 50.0);
}

TEST(ImageFolderDataset, RejectsMissingAndEmptyFolders) {
  test::TempDir dir("images_empty");
  ImageFolderDataset::Config config;
  config.directory = dir.path();
  EXPECT_THROW(ImageFolderDataset{config}, Error);
  config.directory = dir.path() / "missing";
  EXPECT_THROW(ImageFolderDataset{config}, Error);
}

TEST(ImageFolderDataset, CorruptImageThrowsNamingTheFile) {
  test::TempDir dir("images_bad");
  test::writeText(dir.path() / "broken.png", "garbage");
  ImageFolderDataset::Config config;
  config.directory = dir.path();
  ImageFolderDataset dataset(config);  // lazy: opening does not read pixels
  try {
    dataset.frame(0);
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("broken.png"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace carve::dataset
