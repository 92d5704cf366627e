#include "carve_ros/core/sim/sim_renderer.h"

#include <cmath>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/sim/sim_options.h"

namespace carve::sim {
namespace {

// Optical frame at `position` looking along world +x, level (x right = world -y, y down = -z).
Eigen::Isometry3d lookingAlongX(const Eigen::Vector3d& position) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  T.translation() = position;
  return T;
}

geometry::PinholeCamera camera(int width, int height, double fov_deg = 60.0) {
  SimOptions options;
  options.width = width;
  options.height = height;
  options.fov_deg = fov_deg;
  return options.camera();
}

SimRenderer renderer(int supersample = 1, int threads = 0) {
  SimRenderer::Config config;
  config.supersample = supersample;
  config.threads = threads;
  return SimRenderer(SimScene(), config);
}

TEST(SimRenderer, DepthEqualsAnalyticDistanceToRoomFaces) {
  const SimScene scene;
  const SimImage image =
      SimRenderer(scene, {}).render(camera(160, 120, 90.0), lookingAlongX({0.5, 0.0, 1.4}));
  const auto cam = camera(160, 120, 90.0);
  const int wall = scene.surfaceId("wall_x_max"), floor = scene.surfaceId("floor");
  const int ceiling = scene.surfaceId("ceiling"), left = scene.surfaceId("wall_y_max");
  const int right = scene.surfaceId("wall_y_min");
  int checked = 0, on_wall = 0;
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const int id = image.surface_id.at<int>(v, u);
      const double depth = image.depth_m.at<float>(v, u);
      const double x = (u - cam.cx) / cam.fx, y = (v - cam.cy) / cam.fy;
      double expected = NAN;
      if (id == wall) expected = 3.0 - 0.5;  // z-depth, the same for the whole wall
      if (id == floor) expected = 1.4 / y;   // world z = 1.4 - depth * y
      if (id == ceiling) expected = (2.8 - 1.4) / -y;
      if (id == left) expected = 2.5 / -x;  // world y = -depth * x
      if (id == right) expected = -2.5 / x;
      if (std::isnan(expected)) continue;
      EXPECT_NEAR(depth, expected, 2e-6 * expected) << "u=" << u << " v=" << v << " id=" << id;
      ++checked;
      on_wall += id == wall;
    }
  }
  EXPECT_GT(checked, cam.width * cam.height / 2);
  EXPECT_GT(on_wall, cam.width * cam.height / 10);
}

TEST(SimRenderer, DepthAgreesWithSceneRaycastAtEveryPixel) {
  const SimScene scene;
  const auto cam = camera(64, 48);
  Eigen::Isometry3d T = lookingAlongX({-1.0, 0.3, 1.2});
  T.linear() = Eigen::AngleAxisd(2.4, Eigen::Vector3d::UnitZ()).toRotationMatrix() * T.linear();
  const SimImage image = SimRenderer(scene, {}).render(cam, T);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d ray_C = cam.ray(u, v);
      const auto hit = scene.raycast(T.translation(), T.linear() * ray_C);
      ASSERT_TRUE(hit);  // always a wall
      EXPECT_NEAR(image.depth_m.at<float>(v, u), hit->distance_m / ray_C.norm(), 1e-5);
      EXPECT_EQ(image.surface_id.at<int>(v, u), hit->surface_id);
    }
  }
}

class SimRendererSize : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(SimRendererSize, AnyResolutionRenders) {
  const auto [width, height] = GetParam();
  const auto cam = camera(width, height);
  const SimImage image = renderer().render(cam, lookingAlongX({-1.5, -0.5, 1.4}));
  ASSERT_EQ(image.rgb.type(), CV_8UC3);
  ASSERT_EQ(image.depth_m.type(), CV_32FC1);
  ASSERT_EQ(image.surface_id.type(), CV_32SC1);
  EXPECT_EQ(image.rgb.cols, width);
  EXPECT_EQ(image.rgb.rows, height);
  EXPECT_EQ(image.depth_m.size(), image.rgb.size());
  int valid = 0;
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const float d = image.depth_m.at<float>(v, u);
      if (std::isfinite(d)) {
        ++valid;
        EXPECT_GT(d, 0.1f);
        EXPECT_LT(d, 8.0f);
      }
    }
  }
  EXPECT_EQ(valid, width * height);  // a closed room: every ray hits something
  cv::Scalar mean, stddev;
  cv::meanStdDev(image.rgb, mean, stddev);
  EXPECT_GT(mean[0], 30.0);
  if (width * height >= 500) {
    EXPECT_GT(stddev[0], 10.0);  // textured, not flat
  }
}

INSTANTIATE_TEST_SUITE_P(Sizes, SimRendererSize,
                         ::testing::Values(std::make_pair(64, 48), std::make_pair(640, 480),
                                           std::make_pair(33, 17), std::make_pair(9, 7)),
                         [](const auto& info) {
                           return std::to_string(info.param.first) + "x" +
                                  std::to_string(info.param.second);
                         });

TEST(SimRenderer, CoarseAndFineResolutionsSeeTheSameDepth) {
  const Eigen::Isometry3d T = lookingAlongX({-1.5, -0.5, 1.4});
  const SimImage coarse = renderer().render(camera(64, 48), T);
  const SimImage fine = renderer().render(camera(640, 480), T);
  // Coarse pixel u sits at fine pixel 10 u + 4.5 (pixel centres at integers, cx = (w - 1) / 2):
  // the mean of the four fine pixels around it.
  int close = 0;
  for (int v = 0; v < 48; ++v) {
    for (int u = 0; u < 64; ++u) {
      const int fu = 10 * u + 4, fv = 10 * v + 4;
      const double mean =
          0.25 * (fine.depth_m.at<float>(fv, fu) + fine.depth_m.at<float>(fv, fu + 1) +
                  fine.depth_m.at<float>(fv + 1, fu) + fine.depth_m.at<float>(fv + 1, fu + 1));
      close += std::abs(mean - coarse.depth_m.at<float>(v, u)) < 0.01;
    }
  }
  EXPECT_GT(close, 0.95 * 64 * 48);
}

TEST(SimRenderer, DeterministicAndIndependentOfThreads) {
  const auto cam = camera(160, 120);
  const Eigen::Isometry3d T = lookingAlongX({0.2, 0.4, 1.3});
  for (const int supersample : {1, 2}) {
    const SimImage a = renderer(supersample, 1).render(cam, T);
    const SimImage b = renderer(supersample, 3).render(cam, T);
    const SimImage c = renderer(supersample, 0).render(cam, T);
    EXPECT_EQ(cv::norm(a.rgb, b.rgb, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(a.rgb, c.rgb, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(a.depth_m, b.depth_m, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(a.surface_id, c.surface_id, cv::NORM_INF), 0.0);
  }
}

TEST(SimRenderer, SupersamplingKeepsDepthAndSmoothsColour) {
  const auto cam = camera(160, 120);
  const Eigen::Isometry3d T = lookingAlongX({0.2, 0.4, 1.3});
  const SimImage one = renderer(1).render(cam, T);
  const SimImage two = renderer(2).render(cam, T);
  EXPECT_EQ(cv::norm(one.depth_m, two.depth_m, cv::NORM_INF), 0.0);  // depth: centre ray
  const double diff = cv::norm(one.rgb, two.rgb, cv::NORM_L1) / (cam.width * cam.height * 3);
  EXPECT_GT(diff, 0.1);   // rgb differs...
  EXPECT_LT(diff, 20.0);  // ...but only by anti-aliasing
}

TEST(SimRenderer, RejectsBadInput) {
  EXPECT_THROW(renderer(0), Error);
  EXPECT_THROW(renderer(1, -2), Error);
  EXPECT_THROW(renderer().render(geometry::PinholeCamera{}, Eigen::Isometry3d::Identity()), Error);
}

}  // namespace
}  // namespace carve::sim
