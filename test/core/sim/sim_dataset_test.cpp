#include "carve_ros/core/sim/sim_dataset.h"

#include <cmath>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/sim/sim_scene.h"

namespace carve::sim {
namespace {

TEST(SimDataset, FramesCarryImagesAndGroundTruth) {
  const auto data = makeSimDataset("frames=5,width=96,height=72,fps=10,fov_deg=70");
  ASSERT_EQ(data->size(), 5u);
  EXPECT_NE(data->description().find("sim:"), std::string::npos);
  EXPECT_NE(data->description().find("(5 frames)"), std::string::npos);
  const SimScene scene;
  for (std::size_t i = 0; i < data->size(); ++i) {
    const Frame f = data->frame(i);
    EXPECT_EQ(f.index, static_cast<std::int64_t>(i));
    EXPECT_EQ(f.stamp_ns, kStartStamp_ns + static_cast<std::int64_t>(i) * 100000000);
    EXPECT_EQ(f.name, "sim/00000" + std::to_string(i));
    ASSERT_EQ(f.rgb.type(), CV_8UC3);
    EXPECT_EQ(f.rgb.cols, 96);
    EXPECT_EQ(f.rgb.rows, 72);
    ASSERT_EQ(f.ground_truth.depth_m.type(), CV_32FC1);
    EXPECT_EQ(f.ground_truth.depth_m.size(), f.rgb.size());
    ASSERT_TRUE(f.ground_truth.T_W_C && f.ground_truth.camera);
    EXPECT_NEAR(f.ground_truth.camera->fovX(), 70.0 * M_PI / 180.0, 1e-12);
    EXPECT_EQ(f.ground_truth.camera->width, 96);
    EXPECT_TRUE(scene.isFree(f.ground_truth.T_W_C->translation()));
    const Eigen::Matrix3d R = f.ground_truth.T_W_C->linear();
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  }
}

TEST(SimDataset, SameOptionsSameFrames) {
  const auto a = makeSimDataset("frames=4,width=80,height=60");
  const auto b = makeSimDataset("frames=4,width=80,height=60,threads=1");
  const Frame fa = a->frame(3), fb = b->frame(3), fa_again = a->frame(3);
  EXPECT_EQ(cv::norm(fa.rgb, fb.rgb, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(fa.rgb, fa_again.rgb, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(fa.ground_truth.depth_m, fb.ground_truth.depth_m, cv::NORM_INF), 0.0);
  EXPECT_TRUE(fa.ground_truth.T_W_C->isApprox(*fb.ground_truth.T_W_C, 0.0));
  // A different seed re-textures the room but keeps geometry and path.
  const Frame other = makeSimDataset("frames=4,width=80,height=60,seed=9")->frame(3);
  EXPECT_GT(cv::norm(fa.rgb, other.rgb, cv::NORM_L1), 1000.0);
  EXPECT_EQ(cv::norm(fa.ground_truth.depth_m, other.ground_truth.depth_m, cv::NORM_INF), 0.0);
}

TEST(SimDataset, CameraMovesAtTheConfiguredSpeed) {
  const auto data = makeSimDataset("frames=31,width=16,height=12,fps=30,speed=0.6");
  const Eigen::Vector3d start = data->frame(0).ground_truth.T_W_C->translation();
  const Eigen::Vector3d step = data->frame(1).ground_truth.T_W_C->translation();
  EXPECT_NEAR((step - start).head<2>().norm(), 0.6 / 30.0, 0.02 * 0.6 / 30.0);
  EXPECT_GT((data->frame(30).ground_truth.T_W_C->translation() - start).norm(), 0.4);
}

TEST(SimDataset, Errors) {
  EXPECT_THROW(makeSimDataset("frames=3,bogus=1"), Error);
  EXPECT_THROW(makeSimDataset("width=-1"), Error);
  const auto data = makeSimDataset("frames=2,width=16,height=12");
  EXPECT_THROW(data->frame(2), Error);
}

}  // namespace
}  // namespace carve::sim
