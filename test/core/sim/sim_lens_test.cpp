// The built-in scene through a distorted lens and a tilted mount: the images are those of the
// lens (straight edges curve, OpenCV's undistortion gives back the pinhole render), and the
// ground truth of a tilted camera sees gravity where the tilt puts it.
#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/sim/camera_path.h"
#include "carve_ros/core/sim/sim_dataset.h"
#include "carve_ros/core/sim/sim_options.h"
#include "carve_ros/core/sim/sim_renderer.h"

namespace carve::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

// Optical frame at `position` looking along world +x, level (x right = world -y, y down = -z).
Eigen::Isometry3d lookingAlongX(const Eigen::Vector3d& position) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  T.translation() = position;
  return T;
}

SimImage render(const SimOptions& options, const Eigen::Isometry3d& T_W_C, int supersample = 1) {
  SimRenderer::Config config;
  config.supersample = supersample;
  return SimRenderer(SimScene(), config).render(options.camera(), T_W_C, options.lensDistortion());
}

// Worst distance (px) of the floor / far-wall boundary from its least-squares straight line.
double edgeStraightnessError(const SimImage& image, int floor_id, int wall_id, int* samples) {
  std::vector<cv::Point2d> edge;
  for (int u = 0; u < image.surface_id.cols; ++u) {
    for (int v = 1; v < image.surface_id.rows; ++v) {
      if (image.surface_id.at<int>(v, u) == floor_id &&
          image.surface_id.at<int>(v - 1, u) == wall_id) {
        edge.emplace_back(u, v - 0.5);
      }
    }
  }
  *samples = static_cast<int>(edge.size());
  if (edge.size() < 2) return 0.0;
  cv::Vec4d line;  // (vx, vy, x0, y0)
  cv::fitLine(edge, line, cv::DIST_L2, 0, 1e-6, 1e-6);
  double worst = 0.0;
  for (const auto& p : edge) {
    worst = std::max(worst, std::abs((p.x - line[2]) * line[1] - (p.y - line[3]) * line[0]));
  }
  return worst;
}

TEST(SimLens, DistortedRenderCurvesStraightRoomEdges) {
  // Low and level, looking at the far wall (x = 3 m): its edge with the floor crosses the
  // lower third of the image from side to side, where the barrel bends it most.
  const Eigen::Isometry3d T_W_C = lookingAlongX({0.5, 0.0, 0.8});
  const SimScene scene;
  const int floor_id = scene.surfaceId("floor"), wall_id = scene.surfaceId("wall_x_max");
  const SimOptions pinhole = parseSimOptions("width=320,height=240");
  const SimOptions webcam = parseSimOptions("width=320,height=240,distortion=plumb_bob");
  int pinhole_samples = 0, webcam_samples = 0;
  const double straight =
      edgeStraightnessError(render(pinhole, T_W_C), floor_id, wall_id, &pinhole_samples);
  const double curved =
      edgeStraightnessError(render(webcam, T_W_C), floor_id, wall_id, &webcam_samples);
  std::cout << "floor / wall edge off its straight line: pinhole " << straight << " px ("
            << pinhole_samples << " samples), plumb_bob k1=-0.25 " << curved << " px ("
            << webcam_samples << ")\n";
  ASSERT_GT(pinhole_samples, 100);
  ASSERT_GT(webcam_samples, 100);
  EXPECT_LT(straight, 1.0);
  EXPECT_GT(curved, 3.0);  // the sag of a line at y = 0.32 is ~7 px, half of it off the fit
}

struct LensCase {
  const char* options;
  double max_mean_abs_rgb;  // after undistortion, against the pinhole render (0..255)
};

class SimLensUndistortion : public ::testing::TestWithParam<LensCase> {};

// OpenCV (cv::undistort, cv::fisheye::undistortImage, as image_proc's rectify would) maps the
// distorted render back onto the pinhole render of the same pose.
TEST_P(SimLensUndistortion, OpenCvUndistortionGivesBackThePinholeRender) {
  const std::string base = "width=320,height=240,supersample=2,";
  const SimOptions lens_options = parseSimOptions(base + GetParam().options);
  const SimOptions pinhole_options = parseSimOptions(base + "distortion=none");
  const Eigen::Isometry3d T_W_C = CameraPath(CameraPath::Config{}).T_W_C(0.0);
  const SimImage distorted = render(lens_options, T_W_C, 2);
  const SimImage pinhole = render(pinhole_options, T_W_C, 2);

  const geometry::PinholeCamera camera = lens_options.camera();
  cv::Mat K = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  const std::vector<double> D = lens_options.lensDistortion().coefficients;
  cv::Mat map_x, map_y;
  if (lens_options.distortion == geometry::LensDistortion::Model::kEquidistant) {
    cv::fisheye::initUndistortRectifyMap(K, D, cv::Matx33d::eye(), K, distorted.rgb.size(),
                                         CV_32FC1, map_x, map_y);
  } else {
    cv::initUndistortRectifyMap(K, D, cv::Matx33d::eye(), K, distorted.rgb.size(), CV_32FC1, map_x,
                                map_y);
  }
  cv::Mat rgb, depth;
  cv::remap(distorted.rgb, rgb, map_x, map_y, cv::INTER_LINEAR);
  cv::remap(distorted.depth_m, depth, map_x, map_y, cv::INTER_NEAREST);

  // A 2 px margin: bilinear sampling at the border reads outside the image.
  const cv::Rect inner(2, 2, camera.width - 4, camera.height - 4);
  cv::Mat diff;
  cv::absdiff(distorted.rgb, pinhole.rgb, diff);
  const cv::Scalar d = cv::mean(diff(inner));
  const double distorted_error = (d[0] + d[1] + d[2]) / 3.0;
  cv::absdiff(rgb(inner), pinhole.rgb(inner), diff);
  const double mean_abs = (cv::mean(diff)[0] + cv::mean(diff)[1] + cv::mean(diff)[2]) / 3.0;

  std::vector<double> relative;
  for (int v = inner.y; v < inner.y + inner.height; ++v) {
    for (int u = inner.x; u < inner.x + inner.width; ++u) {
      const float a = depth.at<float>(v, u), b = pinhole.depth_m.at<float>(v, u);
      if (std::isfinite(a) && std::isfinite(b)) relative.push_back(std::abs(a - b) / b);
    }
  }
  ASSERT_GT(relative.size(), inner.area() * 0.99);
  std::nth_element(relative.begin(), relative.begin() + relative.size() / 2, relative.end());
  const double median_relative = relative[relative.size() / 2];
  std::cout << GetParam().options << ": mean |rgb - pinhole| " << distorted_error << " distorted, "
            << mean_abs << " undistorted (levels); undistorted depth median "
            << "rel. error " << median_relative << "\n";
  EXPECT_LT(mean_abs, GetParam().max_mean_abs_rgb);
  EXPECT_GT(distorted_error, 3.0 * mean_abs);
  EXPECT_LT(median_relative, 0.002);
}

INSTANTIATE_TEST_SUITE_P(Lenses, SimLensUndistortion,
                         ::testing::Values(LensCase{"distortion=plumb_bob", 8.0},
                                           LensCase{"distortion=plumb_bob,k1=-0.1,k2=0.01,"
                                                    "p1=0.002,p2=-0.001,k3=0.001",
                                                    8.0},
                                           LensCase{"distortion=equidistant,k1=0.05", 8.0}));

TEST(SimLens, GroundTruthCameraStaysThePinholeAndTheDatasetExposesTheLens) {
  const SimDataset dataset(parseSimOptions("frames=2,width=64,height=48,distortion=plumb_bob"));
  const auto frame = dataset.frame(0);
  ASSERT_TRUE(frame.ground_truth.camera);
  EXPECT_DOUBLE_EQ(frame.ground_truth.camera->fx, dataset.options().camera().fx);
  ASSERT_TRUE(dataset.distortion());
  EXPECT_EQ(dataset.distortion()->model, geometry::LensDistortion::Model::kPlumbBob);
  EXPECT_EQ(dataset.distortion()->coefficients, (std::vector<double>{-0.25, 0.08, 0, 0, 0}));
  EXPECT_FALSE(SimDataset(parseSimOptions("frames=1,width=64,height=48")).distortion());
}

TEST(SimLens, TiltedMountPutsGravityWhereTheTiltSays) {
  // A path without pitch or roll of its own: gravity in the optical frame (x right, y down,
  // z forward) of a camera pitched down by t is (0, cos t, sin t), rolled by r about z it is
  // R_z(r)^T of that.
  CameraPath::Config config;
  config.pitch_rad = 0.0;
  config.pitch_sway_rad = 0.0;
  config.roll_sway_rad = 0.0;
  config.tilt_rad = 15.0 * kDeg;
  const Eigen::Vector3d down_W(0.0, 0.0, -1.0);
  for (const double t : {0.0, 0.7, 3.1, 9.4}) {
    const Eigen::Vector3d g_C = CameraPath(config).T_W_C(t).linear().transpose() * down_W;
    EXPECT_NEAR(g_C.x(), 0.0, 1e-12);
    EXPECT_NEAR(g_C.y(), std::cos(15.0 * kDeg), 1e-12);
    EXPECT_NEAR(g_C.z(), std::sin(15.0 * kDeg), 1e-12);
  }
  config.roll_rad = 20.0 * kDeg;
  const Eigen::Vector3d g_C = CameraPath(config).T_W_C(1.0).linear().transpose() * down_W;
  const Eigen::Vector3d expected =
      Eigen::AngleAxisd(20.0 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix().transpose() *
      Eigen::Vector3d(0.0, std::cos(15.0 * kDeg), std::sin(15.0 * kDeg));
  EXPECT_LT((g_C - expected).norm(), 1e-12);

  // Through the dataset: the tilted camera is the untilted one turned by R_x(-tilt) R_z(roll).
  const SimDataset level(parseSimOptions("frames=40,width=32,height=24"));
  const SimDataset tilted(parseSimOptions("frames=40,width=32,height=24,tilt_deg=15,roll_deg=5"));
  const Eigen::Matrix3d mount = (Eigen::AngleAxisd(-15.0 * kDeg, Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(5.0 * kDeg, Eigen::Vector3d::UnitZ()))
                                    .toRotationMatrix();
  for (const double t : {0.0, 0.5, 1.3}) {
    const Eigen::Isometry3d a = level.path().T_W_C(t), b = tilted.path().T_W_C(t);
    EXPECT_LT((a.linear().transpose() * b.linear() - mount).norm(), 1e-12);
    EXPECT_LT((a.translation() - b.translation()).norm(), 1e-12);
  }
}

TEST(SimLens, TiltedCameraKeepsTheRoomInView) {
  // The path's own mean pitch is -11.5 degrees; 15 more (or 15 up, or a 30 degree roll) still
  // shows several surfaces in every frame, none filling the image.
  for (const char* extra : {"tilt_deg=15", "tilt_deg=-15", "tilt_deg=15,roll_deg=30"}) {
    const SimOptions options = parseSimOptions(std::string("width=80,height=60,") + extra);
    CameraPath::Config path_config;
    path_config.tilt_rad = options.tilt_deg * kDeg;
    path_config.roll_rad = options.roll_deg * kDeg;
    const CameraPath path(path_config);
    for (int i = 0; i < options.frames; i += 6) {
      const SimImage image = render(options, path.T_W_C(i / options.fps));
      std::map<int, int> count;
      for (int v = 0; v < image.surface_id.rows; ++v) {
        for (int u = 0; u < image.surface_id.cols; ++u) ++count[image.surface_id.at<int>(v, u)];
      }
      int largest = 0, visible = 0;
      for (const auto& [id, n] : count) {
        largest = std::max(largest, n);
        if (n > 0.02 * image.surface_id.total()) ++visible;
      }
      EXPECT_EQ(count.count(-1), 0u) << extra << " frame " << i;
      EXPECT_LT(largest, 0.8 * image.surface_id.total()) << extra << " frame " << i;
      EXPECT_GE(visible, 3) << extra << " frame " << i;
    }
  }
}

TEST(SimLens, RendererRejectsALensWithoutARayForEveryPixel) {
  SimOptions options = parseSimOptions("width=320,height=240");
  options.distortion = geometry::LensDistortion::Model::kPlumbBob;
  options.k1 = -0.9;  // folds over inside a 60 degree image
  EXPECT_NE(options.validate().find("'distortion'"), std::string::npos) << options.validate();
  EXPECT_THROW(SimRenderer(SimScene(), {})
                   .render(options.camera(), lookingAlongX({0, 0, 1.4}), options.lensDistortion()),
               Error);
}

}  // namespace
}  // namespace carve::sim
