#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "dataset_test_util.h"

namespace carve::dataset {
namespace {

std::string errorOf(const std::string& spec) {
  try {
    openDataset(spec);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

class DatasetFactoryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    for (int i = 0; i < 10; ++i) {
      test::writeColour(dir_.path() / ("img" + std::to_string(i) + ".png"), i);
    }
  }
  test::TempDir dir_{"factory"};
};

TEST_F(DatasetFactoryTest, OpensImagesWithOptions) {
  const auto dataset = openDataset("images:" + dir_.path().string() + ",fps=5,fx=100,cx=4,cy=3");
  ASSERT_EQ(dataset->size(), 10u);
  const Frame frame = dataset->frame(2);
  EXPECT_EQ(frame.stamp_ns, 400000000);  // 2 / 5 Hz
  ASSERT_TRUE(frame.ground_truth.camera.has_value());
  EXPECT_DOUBLE_EQ(frame.ground_truth.camera->fy, 100.0);  // fy defaults to fx
  EXPECT_NE(dataset->description().find("10 frames"), std::string::npos);
}

TEST_F(DatasetFactoryTest, SlicesAndStrides) {
  const auto dataset = openDataset("images:" + dir_.path().string() + ",frames=2:9,stride=3");
  ASSERT_EQ(dataset->size(), 3u);  // 2, 5, 8
  EXPECT_EQ(dataset->frame(0).name, "img2.png");
  EXPECT_EQ(dataset->frame(1).name, "img5.png");
  EXPECT_EQ(dataset->frame(2).index, 8);  // the source index is kept
  EXPECT_THROW(dataset->frame(3), Error);
  EXPECT_EQ(openDataset("images:" + dir_.path().string() + ",frames=7:")->size(), 3u);
  EXPECT_EQ(openDataset("images:" + dir_.path().string() + ",frames=:4")->size(), 4u);
  EXPECT_EQ(openDataset("images:" + dir_.path().string() + ",stride=4")->size(), 3u);
}

TEST_F(DatasetFactoryTest, RejectsBadSpecsListingWhatIsValid) {
  const std::string dir = dir_.path().string();
  const std::string unknown_kind = errorOf("video:" + dir);
  EXPECT_NE(unknown_kind.find("unknown kind 'video'"), std::string::npos) << unknown_kind;
  EXPECT_NE(unknown_kind.find("7scenes:DIR"), std::string::npos) << unknown_kind;
  const std::string unknown_option = errorOf("images:" + dir + ",fsp=3");
  EXPECT_NE(unknown_option.find("unknown option 'fsp'"), std::string::npos) << unknown_option;
  EXPECT_NE(unknown_option.find("fps"), std::string::npos) << unknown_option;
  EXPECT_NE(errorOf("images:" + dir + ",fps=abc").find("expects a number"), std::string::npos);
  EXPECT_NE(errorOf("images:" + dir + ",frames=5:2").find("empty"), std::string::npos);
  EXPECT_NE(errorOf("images:" + dir + ",frames=20:30").find("past the end"), std::string::npos);
  EXPECT_NE(errorOf("images:" + dir + ",stride=0").find("stride"), std::string::npos);
  EXPECT_NE(errorOf("images:" + dir + ",frames=3").find("A:B"), std::string::npos);
  EXPECT_NE(errorOf("images").find("needs a path"), std::string::npos);
  EXPECT_NE(errorOf("images:" + dir + ",fps=1,fps=2").find("twice"), std::string::npos);
  EXPECT_NE(errorOf("images:" + dir + ",fx=100").find("cx"), std::string::npos);
  EXPECT_FALSE(errorOf("7scenes:" + dir + "/missing").empty());
}

}  // namespace
}  // namespace carve::dataset

namespace carve::dataset {
namespace {

TEST(DatasetFactorySim, PassesSceneOptionsAndSlices) {
  // "frames=N" without a colon is the scene's own frame count; "frames=A:B" a slice.
  const auto scene = openDataset("sim:frames=6,width=64,height=48");
  ASSERT_EQ(scene->size(), 6u);
  const Frame frame = scene->frame(1);
  EXPECT_EQ(frame.rgb.cols, 64);
  EXPECT_EQ(frame.rgb.rows, 48);
  EXPECT_TRUE(frame.ground_truth.T_W_C.has_value());
  const auto sliced = openDataset("sim:frames=6,width=64,height=48,stride=2");
  EXPECT_EQ(sliced->size(), 3u);
  EXPECT_EQ(sliced->frame(1).index, 2);
  EXPECT_THROW(openDataset("sim:bogus_option=1"), Error);
}

}  // namespace
}  // namespace carve::dataset
