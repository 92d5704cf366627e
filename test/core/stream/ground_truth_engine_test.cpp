#include "carve_ros/core/stream/ground_truth_engine.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/seven_scenes_dataset.h"
#include "carve_ros/core/engine/preprocess.h"
#include "carve_ros/core/geometry/rotation.h"
#include "test_support.h"

namespace carve::stream {
namespace {

// A window of frames with smooth ground-truth depth (a few holes), a moving camera and the
// 7-Scenes intrinsics scaled to the image size.
std::vector<Frame> makeFrames(int count, int width = 640, int height = 480, int first = 0) {
  std::vector<Frame> frames;
  for (int i = 0; i < count; ++i) {
    Frame f;
    f.index = first + i;
    f.name = "f" + std::to_string(f.index);
    f.rgb = cv::Mat(height, width, CV_8UC3, cv::Scalar(100, 120, 140));
    f.ground_truth.depth_m.create(height, width, CV_32FC1);
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        f.ground_truth.depth_m.at<float>(y, x) =
            (x % 37 == 0 && y % 41 == 0)
                ? 0.0f
                : 2.0f + 0.5f * std::sin(0.02f * x + 0.1f * i) + 0.3f * std::cos(0.03f * y);
      }
    }
    Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
    T_W_C.linear() = geometry::rotationFromAxisAngle(Eigen::Vector3d(0.1, 0.3 + 0.05 * i, 0.02));
    T_W_C.translation() = Eigen::Vector3d(1.0 + 0.1 * f.index, -0.5, 0.3 + 0.02 * f.index);
    f.ground_truth.T_W_C = T_W_C;
    const double s = width / 640.0;
    f.ground_truth.camera =
        geometry::PinholeCamera{585.0 * s, 585.0 * s, 0.5 * width, 0.5 * height, width, height};
    frames.push_back(f);
  }
  return frames;
}

Eigen::Isometry3d poseOf(const engine::FramePrediction& f) {
  return geometry::poseFromCameraFromWorld(f.T_C_W);
}

// The ground-truth depth at network pixel (u, v), as PreprocessInfo maps it back.
float gtDepthAt(const Frame& frame, const engine::PreprocessInfo& info, int u, int v) {
  const double sx = static_cast<double>(info.resized_width) / info.original_width;
  const double sy = static_cast<double>(info.resized_height) / info.original_height;
  const int x = std::lround((u + info.offset_x) / sx);
  const int y = std::lround((v + info.offset_y) / sy);
  return frame.ground_truth.depth_m.at<float>(std::min(y, frame.rgb.rows - 1),
                                              std::min(x, frame.rgb.cols - 1));
}

// With no corruption, every output equals the ground truth mapped by the window's Sim(3).
void expectExactUpToWindowSim3(const std::vector<Frame>& frames,
                               const engine::WindowPrediction& prediction,
                               const GroundTruthEngine::WindowTruth& truth) {
  const geometry::Sim3& S = truth.S_out_W;
  ASSERT_EQ(prediction.frames.size(), frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto& out = prediction.frames[i];
    const Eigen::Isometry3d expected = S.applyToPose(*frames[i].ground_truth.T_W_C);
    const Eigen::Isometry3d pose = poseOf(out);
    EXPECT_LT((pose.translation() - expected.translation()).norm(), 1e-9) << "frame " << i;
    EXPECT_LT(geometry::rotationDistance(pose.linear(), expected.linear()), 1e-9);
    const int W = out.preprocess.network_width, H = out.preprocess.network_height;
    for (int v = 0; v < H; v += 7) {
      for (int u = 0; u < W; u += 5) {
        const float d = gtDepthAt(frames[i], out.preprocess, u, v);
        if (!(d > 0.0f)) {
          EXPECT_FLOAT_EQ(out.depth_conf.at<float>(v, u), 1.05f);
          continue;
        }
        EXPECT_NEAR(out.depth.at<float>(v, u), S.scale * d, 1e-5 * S.scale * d);
        EXPECT_FLOAT_EQ(out.depth_conf.at<float>(v, u), 20.0f);
        // The point head: the ground-truth point through the network pixel's ray.
        const auto& cam = *frames[i].ground_truth.camera;
        const double sx = static_cast<double>(out.preprocess.resized_width) / cam.width;
        const double sy = static_cast<double>(out.preprocess.resized_height) / cam.height;
        const Eigen::Vector3d p_C =
            d * cam.ray((u + out.preprocess.offset_x) / sx, (v + out.preprocess.offset_y) / sy);
        const Eigen::Vector3d p = S.apply(*frames[i].ground_truth.T_W_C * p_C);
        const cv::Vec3f q = out.world_points.at<cv::Vec3f>(v, u);
        EXPECT_LT((Eigen::Vector3d(q[0], q[1], q[2]) - p).norm(), 1e-5 * S.scale * d);
      }
    }
  }
}

TEST(GroundTruthEngine, ExactReportsTheNetworkConventions) {
  const auto frames = makeFrames(4);
  GroundTruthEngine engine({});
  const auto prediction = engine.predict(frames);
  EXPECT_EQ(prediction.engine_name, "groundtruth");
  EXPECT_EQ(engine.name(), "groundtruth");
  const auto& f0 = prediction.frames[0];
  // 640x480 -> 518 x round(388.5 / 14) * 14 = 518 x 392, as the engine's preprocessing.
  EXPECT_EQ(f0.preprocess.network_width, 518);
  EXPECT_EQ(f0.preprocess.network_height, 392);
  const auto reference = engine::preprocessImage(frames[0].rgb).info;
  EXPECT_EQ(f0.preprocess.resized_height, reference.resized_height);
  EXPECT_EQ(f0.preprocess.network_height, reference.network_height);
  EXPECT_DOUBLE_EQ(f0.preprocess.offset_y, reference.offset_y);
  ASSERT_EQ(f0.depth.rows, 392);
  ASSERT_EQ(f0.depth.cols, 518);
  EXPECT_EQ(f0.world_points.type(), CV_32FC3);
  // Intrinsics from FoV: the principal point at the centre, focal lengths as scaled.
  EXPECT_NEAR(f0.camera.fx, 585.0 * 518 / 640, 1e-9);
  EXPECT_NEAR(f0.camera.fy, 585.0 * 392 / 480, 1e-9);
  EXPECT_DOUBLE_EQ(f0.camera.cx, 259.0);
  EXPECT_DOUBLE_EQ(f0.camera.cy, 196.0);
  // Window-local world = the first camera.
  EXPECT_TRUE(f0.T_C_W.isApprox(Eigen::Matrix<double, 3, 4>::Identity(), 1e-12));
  // VGGT normalisation: mean distance of the valid points to the origin is 1.
  double sum = 0.0;
  std::size_t count = 0;
  for (const auto& f : prediction.frames) {
    for (int v = 0; v < f.depth.rows; ++v) {
      for (int u = 0; u < f.depth.cols; ++u) {
        if (f.depth_conf.at<float>(v, u) < 10.0f) continue;
        const cv::Vec3f p = f.world_points.at<cv::Vec3f>(v, u);
        sum += std::sqrt(p.dot(p));
        ++count;
      }
    }
  }
  EXPECT_NEAR(sum / count, 1.0, 1e-6);
  expectExactUpToWindowSim3(frames, prediction, engine.lastWindow());
  EXPECT_NEAR(engine.lastWindow().S_out_W.scale, 1.0 / engine.lastWindow().normalisation_m, 1e-12);
}

TEST(GroundTruthEngine, CropsTallImagesAndRoundsHalfToEven) {
  // 480x640 portrait: 640 * 518 / 480 / 14 = 49.33 -> 686, centre crop to 518 (offset 84).
  GroundTruthEngine engine({});
  const auto tall = makeFrames(2, 480, 640);
  const auto p = engine.predict(tall);
  EXPECT_EQ(p.frames[0].preprocess.resized_height, 686);
  EXPECT_EQ(p.frames[0].preprocess.network_height, 518);
  EXPECT_DOUBLE_EQ(p.frames[0].preprocess.offset_y, 84.0);
  EXPECT_DOUBLE_EQ(p.frames[0].preprocess.offset_y,
                   engine::preprocessImage(tall[0].rgb).info.offset_y);
  expectExactUpToWindowSim3(tall, p, engine.lastWindow());
  // 74x33: 33 * 518 / 74 / 14 = 16.5 -> 16 (half to even) -> 224.
  const auto odd = makeFrames(1, 74, 33);
  const auto q = engine.predict(odd);
  EXPECT_EQ(q.frames[0].preprocess.network_height, 224);
  EXPECT_EQ(engine::preprocessImage(odd[0].rgb).info.network_height, 224);
}

TEST(GroundTruthEngine, RandomSim3KeepsGeometryExactUpToTheSim3) {
  GroundTruthEngine::Config config;
  config.random_sim3 = true;
  GroundTruthEngine engine(config);
  const auto frames = makeFrames(3);
  const auto prediction = engine.predict(frames);
  const auto& S = engine.lastWindow().S_out_W;
  // A real Sim(3): first camera no longer at the origin, scale away from 1/normalisation.
  EXPECT_GT(poseOf(prediction.frames[0]).translation().norm(), 1e-3);
  EXPECT_GT(std::abs(S.scale * engine.lastWindow().normalisation_m - 1.0), 1e-3);
  expectExactUpToWindowSim3(frames, prediction, engine.lastWindow());
}

TEST(GroundTruthEngine, DeterministicPerSeedAndWindow) {
  GroundTruthEngine::Config config;
  config.corruption = GroundTruthEngine::Corruption::parse("depth=0.02,trans=0.01,rot=0.5,seed=3");
  const auto frames = makeFrames(3);
  GroundTruthEngine a(config), b(config);
  const auto pa = a.predict(frames);
  const auto pb = b.predict(frames);
  EXPECT_EQ(cv::norm(pa.frames[2].depth, pb.frames[2].depth, cv::NORM_INF), 0.0);
  EXPECT_TRUE(pa.frames[2].T_C_W.isApprox(pb.frames[2].T_C_W, 0.0));
  config.corruption.seed = 4;
  const auto pc = GroundTruthEngine(config).predict(frames);
  EXPECT_GT(cv::norm(pa.frames[2].depth, pc.frames[2].depth, cv::NORM_INF), 0.0);
  // Another window (other first frame) draws other noise under the same seed.
  const auto shifted = makeFrames(3, 640, 480, 10);
  GroundTruthEngine d(GroundTruthEngine::Config{a.config()});
  const auto pd = d.predict(shifted);
  EXPECT_NE(d.lastWindow().S_out_W.scale, a.lastWindow().S_out_W.scale);
}

TEST(GroundTruthEngine, NoiseStatisticsAsRequested) {
  GroundTruthEngine::Config config;
  config.corruption =
      GroundTruthEngine::Corruption::parse("depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=11");
  EXPECT_TRUE(config.randomSim3());  // on by default once corrupted
  GroundTruthEngine engine(config);
  double depth_sq = 0.0, trans_sq = 0.0, rot_sq = 0.0;
  std::size_t depth_n = 0, pose_n = 0;
  for (int window = 0; window < 20; ++window) {
    const auto frames = makeFrames(4, 160, 120, window * 4);
    const auto p = engine.predict(frames);
    const auto& truth = engine.lastWindow();
    // FoV off by exactly +-3 %, both axes.
    EXPECT_NEAR(std::abs(truth.fov_factor - 1.0), 0.03, 1e-12);
    const double true_fov_x = 2.0 * std::atan(320.0 / 585.0);  // 7-Scenes, any resolution
    EXPECT_NEAR(p.frames[0].camera.fovX() / true_fov_x, truth.fov_factor, 1e-9);
    const geometry::Sim3 S_W_out = truth.S_out_W.inverse();
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const auto& out = p.frames[i];
      for (int v = 0; v < out.depth.rows; v += 3) {
        for (int u = 0; u < out.depth.cols; u += 3) {
          const float d = gtDepthAt(frames[i], out.preprocess, u, v);
          if (!(d > 0.0f)) continue;
          const double rel = out.depth.at<float>(v, u) / (truth.S_out_W.scale * d) - 1.0;
          depth_sq += rel * rel;
          ++depth_n;
        }
      }
      if (i == 0) continue;  // the reference frame is exact
      const Eigen::Isometry3d pose_W = S_W_out.applyToPose(poseOf(out));
      const Eigen::Isometry3d& gt = *frames[i].ground_truth.T_W_C;
      // Position noise is drawn in the first camera's metric frame: undo S to compare.
      trans_sq += (pose_W.translation() - gt.translation()).squaredNorm();
      const double angle = geometry::rotationDistance(pose_W.linear(), gt.linear());
      rot_sq += angle * angle;
      ++pose_n;
    }
  }
  EXPECT_NEAR(std::sqrt(depth_sq / depth_n), 0.02, 0.002);
  EXPECT_NEAR(std::sqrt(trans_sq / pose_n), 0.01, 0.002);            // RMS norm
  EXPECT_NEAR(std::sqrt(rot_sq / pose_n) * 180.0 / M_PI, 0.5, 0.1);  // RMS angle
}

TEST(GroundTruthEngine, HolesLowConfidenceAndOutlierPatches) {
  GroundTruthEngine::Config config;
  config.corruption =
      GroundTruthEngine::Corruption::parse("holes=0.1,lowconf=0.2,outliers=0.05,seed=5,sim3=0");
  std::optional<bool> sim3;
  GroundTruthEngine::Corruption::parse("sim3=0", &sim3);
  ASSERT_TRUE(sim3.has_value());
  config.random_sim3 = *sim3;
  GroundTruthEngine engine(config);
  const auto frames = makeFrames(6);
  const auto p = engine.predict(frames);
  std::size_t hole = 0, low = 0, high = 0, wrong_high = 0, total = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto& out = p.frames[i];
    for (int v = 0; v < out.depth.rows; ++v) {
      for (int u = 0; u < out.depth.cols; ++u) {
        const float d = gtDepthAt(frames[i], out.preprocess, u, v);
        if (!(d > 0.0f)) continue;
        ++total;
        const float c = out.depth_conf.at<float>(v, u);
        EXPECT_GE(c, 1.0f);
        EXPECT_GT(out.depth.at<float>(v, u), 0.0f);  // the network always answers
        if (c < 1.2f) {
          ++hole;
        } else if (c < 10.0f) {
          ++low;
        } else {
          ++high;
          const double rel = out.depth.at<float>(v, u) / (engine.lastWindow().S_out_W.scale * d);
          wrong_high += std::abs(rel - 1.0) > 1e-4;  // gross outliers with normal confidence
        }
      }
    }
  }
  EXPECT_NEAR(static_cast<double>(hole) / total, 0.1, 0.02);
  EXPECT_NEAR(static_cast<double>(low) / total, 0.2, 0.03);
  EXPECT_NEAR(static_cast<double>(wrong_high) / total, 0.05, 0.015);
  EXPECT_GT(high, wrong_high);
}

TEST(GroundTruthEngine, ParsesCorruptionAndRejectsBadInput) {
  const auto c =
      GroundTruthEngine::Corruption::parse("depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=7");
  EXPECT_DOUBLE_EQ(c.depth_rel_noise, 0.02);
  EXPECT_DOUBLE_EQ(c.trans_noise_m, 0.01);
  EXPECT_DOUBLE_EQ(c.rot_noise_deg, 0.5);
  EXPECT_DOUBLE_EQ(c.fov_rel_error, 0.03);
  EXPECT_EQ(c.seed, 7u);
  EXPECT_TRUE(c.any());
  EXPECT_FALSE(GroundTruthEngine::Corruption::parse("").any());
  EXPECT_FALSE(GroundTruthEngine::Corruption::parse("seed=3").any());
  try {
    GroundTruthEngine::Corruption::parse("noise=0.1");
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("valid: depth"), std::string::npos) << e.what();
  }
  EXPECT_THROW(GroundTruthEngine::Corruption::parse("depth=abc"), Error);
  EXPECT_THROW(GroundTruthEngine::Corruption::parse("depth=-1"), Error);
  EXPECT_THROW(GroundTruthEngine::Corruption::parse("holes=0.7,lowconf=0.5"), Error);
  EXPECT_THROW(GroundTruthEngine::Corruption::parse("seed=x"), Error);
  EXPECT_THROW(GroundTruthEngine::Corruption::parse("sim3=maybe"), Error);
  GroundTruthEngine::Config bad;
  bad.sim3_min_scale = 0.0;
  EXPECT_THROW(GroundTruthEngine{bad}, Error);
}

// Pins a few outputs of one corrupted window (every key, random Sim(3)) for a fixed seed, so a
// change to the order or number of draws shows. The values are those of libstdc++'s
// std::normal_distribution and mt19937_64 (the latter is fixed by the standard).
TEST(GroundTruthEngine, FixedSeedOutputsArePinned) {
  GroundTruthEngine::Config config;
  config.corruption = GroundTruthEngine::Corruption::parse(
      "depth=0.02,trans=0.01,rot=0.5,fov=0.03,holes=0.05,lowconf=0.1,outliers=0.05,seed=9");
  GroundTruthEngine engine(config);
  const auto frames = makeFrames(5, 160, 120, 3);
  const auto p = engine.predict(frames);
  const auto& truth = engine.lastWindow();
  const Eigen::Vector3d t3 = poseOf(p.frames[3]).translation();
  const cv::Vec3f q = p.frames[4].world_points.at<cv::Vec3f>(50, 70);
  auto near = [](double expected) { return 1e-9 * std::max(1.0, std::abs(expected)); };
  EXPECT_NEAR(truth.normalisation_m, 2.5490467750064409, near(2.549));
  EXPECT_DOUBLE_EQ(truth.fov_factor, 1.03);
  EXPECT_NEAR(truth.S_out_W.scale, 0.6238964801623138, near(0.62));
  EXPECT_NEAR(t3.x(), -0.27985495392134352, near(0.28));
  EXPECT_NEAR(t3.y(), 0.35216610443676216, near(0.35));
  EXPECT_NEAR(t3.z(), -0.17166097240817077, near(0.17));
  EXPECT_NEAR(p.frames[2].depth.at<float>(20, 10), 1.40365016, 1e-6);
  EXPECT_NEAR(p.frames[1].depth.at<float>(77, 133), 1.67164886, 1e-6);
  EXPECT_FLOAT_EQ(p.frames[4].depth_conf.at<float>(50, 70), 20.0f);
  EXPECT_NEAR(q[0], -0.45183143, 1e-6);
  EXPECT_NEAR(q[1], -0.293717802, 1e-6);
  EXPECT_NEAR(q[2], 0.716095626, 1e-6);
  EXPECT_NEAR(cv::sum(p.frames[0].depth)[0], 290590.43738955259, 1e-3);
  EXPECT_NEAR(cv::sum(p.frames[3].depth_conf)[0], 3481740.0995082855, 1e-3);
}

// Frame k's pose relative to frame 0, as reported (in the output frame) and as true.
Eigen::Isometry3d reportedRelative(const engine::WindowPrediction& p, std::size_t k) {
  return poseOf(p.frames[0]).inverse() * poseOf(p.frames[k]);
}
Eigen::Isometry3d trueRelative(const std::vector<Frame>& frames, std::size_t k) {
  return frames[0].ground_truth.T_W_C->inverse() * *frames[k].ground_truth.T_W_C;
}

TEST(GroundTruthEngine, DriftRotGrowsAcrossTheWindowAboutOneAxis) {
  GroundTruthEngine::Config config;
  config.corruption = GroundTruthEngine::Corruption::parse("drift_rot=2,seed=3");
  EXPECT_TRUE(config.randomSim3());  // drift is corruption: the random Sim(3) is on
  GroundTruthEngine engine(config);
  const std::size_t n = 6;
  std::vector<Eigen::Vector3d> axes;
  for (int window = 0; window < 3; ++window) {
    const auto frames = makeFrames(n, 160, 120, 10 * window);
    const auto p = engine.predict(frames);
    const auto& truth = engine.lastWindow();
    EXPECT_NEAR(truth.drift_axis.norm(), 1.0, 1e-12);
    axes.push_back(truth.drift_axis);
    for (std::size_t k = 0; k < n; ++k) {
      const Eigen::Isometry3d reported = reportedRelative(p, k);
      const Eigen::Isometry3d gt = trueRelative(frames, k);
      // The extra rotation, measured against the truth in the first camera's frame.
      const Eigen::Matrix3d extra = reported.linear() * gt.linear().transpose();
      const Eigen::AngleAxisd aa(extra);
      const double expected_deg = 2.0 * k / (n - 1);
      EXPECT_NEAR(aa.angle() * 180.0 / M_PI, expected_deg, 1e-7) << "frame " << k;
      if (k > 0) {
        EXPECT_LT((aa.axis() - truth.drift_axis).norm(), 1e-6) << "frame " << k;
      }
      // Rotated about the first camera: positions turn with it, their length is kept.
      const Eigen::Vector3d t_gt = truth.S_out_W.scale * gt.translation();
      EXPECT_LT((reported.translation() - extra * t_gt).norm(), 1e-9) << "frame " << k;
      // Depth is each frame's true depth (scaled into the window only).
      const auto& out = p.frames[k];
      for (int v = 0; v < out.depth.rows; v += 11) {
        for (int u = 0; u < out.depth.cols; u += 13) {
          const float d = gtDepthAt(frames[k], out.preprocess, u, v);
          if (d > 0.0f) {
            EXPECT_NEAR(out.depth.at<float>(v, u), truth.S_out_W.scale * d,
                        1e-5 * truth.S_out_W.scale * d);
          }
        }
      }
    }
  }
  // One axis per window: another window draws another.
  EXPECT_GT((axes[0] - axes[1]).norm(), 1e-3);
  EXPECT_GT((axes[1] - axes[2]).norm(), 1e-3);
}

TEST(GroundTruthEngine, DriftScaleScalesTranslationsAgainstTheDepth) {
  GroundTruthEngine::Config config;
  config.corruption = GroundTruthEngine::Corruption::parse("drift_scale=0.05,seed=4");
  GroundTruthEngine engine(config);
  int longer = 0, shorter = 0;
  for (int window = 0; window < 12; ++window) {
    const auto frames = makeFrames(5, 160, 120, 7 * window);
    const auto p = engine.predict(frames);
    const auto& truth = engine.lastWindow();
    EXPECT_NEAR(std::abs(truth.drift_scale - 1.0), 0.05, 1e-12);
    (truth.drift_scale > 1.0 ? longer : shorter) += 1;
    for (std::size_t k = 1; k < frames.size(); ++k) {
      const Eigen::Isometry3d reported = reportedRelative(p, k);
      const Eigen::Isometry3d gt = trueRelative(frames, k);
      // The depth's scale is S_out_W's; the translation's is drift_scale times more.
      const double ratio =
          reported.translation().norm() / (truth.S_out_W.scale * gt.translation().norm());
      EXPECT_NEAR(ratio, truth.drift_scale, 1e-9) << "window " << window << " frame " << k;
      EXPECT_LT(geometry::rotationDistance(reported.linear(), gt.linear()), 1e-9);
      const auto& out = p.frames[k];
      const int u = out.depth.cols / 2, v = out.depth.rows / 2;
      const float d = gtDepthAt(frames[k], out.preprocess, u, v);
      ASSERT_GT(d, 0.0f);
      EXPECT_NEAR(out.depth.at<float>(v, u), truth.S_out_W.scale * d,
                  1e-5 * truth.S_out_W.scale * d);
    }
  }
  EXPECT_GT(longer, 0);  // the sign is drawn per window
  EXPECT_GT(shorter, 0);
}

// The drift keys draw from their own stream: with them at 0 every output is bit-identical to
// the same keys without them, and with them set the depth, FoV and Sim(3) draws are unchanged.
TEST(GroundTruthEngine, DriftKeysLeaveTheOtherDrawsAlone) {
  const std::string base =
      "depth=0.02,trans=0.01,rot=0.5,fov=0.03,holes=0.05,lowconf=0.1,outliers=0.05,seed=9";
  const auto frames = makeFrames(5, 160, 120, 3);
  auto run = [&](const std::string& spec, GroundTruthEngine::WindowTruth* truth) {
    GroundTruthEngine::Config config;
    config.corruption = GroundTruthEngine::Corruption::parse(spec);
    GroundTruthEngine engine(config);
    auto p = engine.predict(frames);
    *truth = engine.lastWindow();
    return p;
  };
  GroundTruthEngine::WindowTruth t_base, t_zero, t_drift, t_drift_again;
  const auto p_base = run(base, &t_base);
  const auto p_zero = run(base + ",drift_rot=0,drift_scale=0", &t_zero);
  const auto p_drift = run(base + ",drift_rot=1,drift_scale=0.02", &t_drift);
  const auto p_again = run(base + ",drift_rot=1,drift_scale=0.02", &t_drift_again);
  const auto p_other = [&] {
    GroundTruthEngine::WindowTruth t;
    return run(
        "depth=0.02,trans=0.01,rot=0.5,fov=0.03,holes=0.05,lowconf=0.1,outliers=0.05,"
        "drift_rot=1,drift_scale=0.02,seed=10",
        &t);
  }();
  EXPECT_EQ(t_base.S_out_W.scale, t_drift.S_out_W.scale);
  EXPECT_EQ(t_base.fov_factor, t_drift.fov_factor);
  EXPECT_EQ(t_base.normalisation_m, t_drift.normalisation_m);
  bool drifted = false, other_seed_differs = false;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(cv::norm(p_base.frames[i].depth, p_zero.frames[i].depth, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(p_base.frames[i].world_points, p_zero.frames[i].world_points, cv::NORM_INF),
              0.0);
    EXPECT_TRUE(p_base.frames[i].T_C_W == p_zero.frames[i].T_C_W) << "frame " << i;
    EXPECT_EQ(cv::norm(p_base.frames[i].depth, p_drift.frames[i].depth, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(p_base.frames[i].depth_conf, p_drift.frames[i].depth_conf, cv::NORM_INF),
              0.0);
    EXPECT_TRUE(p_drift.frames[i].T_C_W == p_again.frames[i].T_C_W) << "frame " << i;
    EXPECT_EQ(
        cv::norm(p_drift.frames[i].world_points, p_again.frames[i].world_points, cv::NORM_INF),
        0.0);
    drifted |= !p_base.frames[i].T_C_W.isApprox(p_drift.frames[i].T_C_W, 1e-6);
    other_seed_differs |= !p_drift.frames[i].T_C_W.isApprox(p_other.frames[i].T_C_W, 1e-6);
  }
  EXPECT_TRUE(drifted);
  EXPECT_TRUE(other_seed_differs);
  EXPECT_EQ(t_drift.drift_axis, t_drift_again.drift_axis);
}

TEST(GroundTruthEngine, DriftKeysParseValidateAndRoundTrip) {
  const auto c = GroundTruthEngine::Corruption::parse(
      "depth=0.02,rot=0.5,drift_rot=0.123456789,drift_scale=0.02,seed=5");
  EXPECT_DOUBLE_EQ(c.drift_rot_deg, 0.123456789);
  EXPECT_DOUBLE_EQ(c.drift_scale_rel, 0.02);
  EXPECT_TRUE(GroundTruthEngine::Corruption::parse("drift_rot=0.5").any());
  EXPECT_TRUE(GroundTruthEngine::Corruption::parse("drift_scale=0.01").any());
  EXPECT_FALSE(GroundTruthEngine::Corruption::parse("drift_rot=0,drift_scale=0").any());
  // Every field survives toString -> parse exactly.
  GroundTruthEngine::Corruption all;
  all.depth_rel_noise = 0.1 + 0.2;  // not short in decimal
  all.trans_noise_m = 0.01;
  all.rot_noise_deg = 1.0 / 3.0;
  all.fov_rel_error = 0.03;
  all.holes_fraction = 0.05;
  all.low_conf_fraction = 0.1;
  all.outlier_fraction = 0.05;
  all.drift_rot_deg = 0.123456789;
  all.drift_scale_rel = 0.02;
  all.seed = 12345678901234ULL;
  const std::string text = all.toString();
  EXPECT_NE(text.find("drift_rot=0.123456789"), std::string::npos) << text;
  EXPECT_NE(text.find("drift_scale=0.02"), std::string::npos) << text;
  const auto back = GroundTruthEngine::Corruption::parse(text);
  EXPECT_EQ(back.depth_rel_noise, all.depth_rel_noise);
  EXPECT_EQ(back.trans_noise_m, all.trans_noise_m);
  EXPECT_EQ(back.rot_noise_deg, all.rot_noise_deg);
  EXPECT_EQ(back.fov_rel_error, all.fov_rel_error);
  EXPECT_EQ(back.holes_fraction, all.holes_fraction);
  EXPECT_EQ(back.low_conf_fraction, all.low_conf_fraction);
  EXPECT_EQ(back.outlier_fraction, all.outlier_fraction);
  EXPECT_EQ(back.drift_rot_deg, all.drift_rot_deg);
  EXPECT_EQ(back.drift_scale_rel, all.drift_scale_rel);
  EXPECT_EQ(back.seed, all.seed);
  // Out of range: the message names the key.
  for (const std::string bad :
       {"drift_rot=-1", "drift_rot=91", "drift_scale=-0.1", "drift_scale=0.5", "drift_rot=nan"}) {
    const std::string key = bad.substr(0, bad.find('='));
    try {
      GroundTruthEngine::Corruption::parse(bad);
      ADD_FAILURE() << bad << ": expected carve::Error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
  try {
    GroundTruthEngine::Corruption::parse("drift=1");
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("drift_rot"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("drift_scale"), std::string::npos) << e.what();
  }
  GroundTruthEngine::Config config;
  config.corruption.drift_scale_rel = 0.7;
  try {
    GroundTruthEngine engine(config);
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("drift_scale"), std::string::npos) << e.what();
  }
}

TEST(GroundTruthEngine, MissingGroundTruthIsAnError) {
  GroundTruthEngine engine({});
  auto frames = makeFrames(2);
  frames[1].ground_truth.T_W_C.reset();
  try {
    engine.predict(frames);
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(engine.predict({}), Error);
}

// cancel() (WindowEngine's shutdown hook) makes predict() throw carve::Cancelled, also for a
// window that starts after it, until clearCancel(); the engine's output is then unchanged.
TEST(GroundTruthEngine, CancelIsStickyUntilClearedAndChangesNothing) {
  GroundTruthEngine::Config config;
  config.corruption = GroundTruthEngine::Corruption::parse("depth=0.02,trans=0.01,seed=5");
  const auto frames = makeFrames(3);
  const auto reference = GroundTruthEngine(config).predict(frames);
  GroundTruthEngine engine(config);
  WindowEngine& base = engine;
  base.cancel();
  for (int attempt = 0; attempt < 2; ++attempt) {
    try {
      engine.predict(frames);
      FAIL() << "expected carve::Cancelled";
    } catch (const Cancelled& e) {
      EXPECT_NE(std::string(e.what()).find("cancelled"), std::string::npos) << e.what();
    }
  }
  base.clearCancel();
  const auto again = engine.predict(frames);
  ASSERT_EQ(again.frames.size(), reference.frames.size());
  for (std::size_t i = 0; i < again.frames.size(); ++i) {
    EXPECT_EQ(cv::norm(again.frames[i].depth, reference.frames[i].depth, cv::NORM_INF), 0.0);
    EXPECT_TRUE(again.frames[i].T_C_W.isApprox(reference.frames[i].T_C_W, 0.0));
  }
}

TEST(GroundTruthEngine, RealSevenScenesWindowIsExactUpToItsSim3) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  dataset::SevenScenesDataset::Config data;
  data.directory = dir;
  const dataset::SevenScenesDataset scenes(data);
  std::vector<Frame> frames;
  for (std::size_t i = 0; i < 16; i += 3) frames.push_back(scenes.frame(i));
  GroundTruthEngine::Config config;
  config.random_sim3 = true;
  GroundTruthEngine engine(config);
  const auto prediction = engine.predict(frames);
  // 7-Scenes' principal point is the image centre, so the FoV camera is the true one.
  EXPECT_NEAR(prediction.frames[0].camera.fx, 585.0 * 518 / 640, 1e-9);
  EXPECT_NEAR(prediction.frames[0].camera.fy, 585.0 * 392 / 480, 1e-9);
  // A kitchen seen from ~1-3 m: the normalisation is of that order.
  EXPECT_GT(engine.lastWindow().normalisation_m, 0.5);
  EXPECT_LT(engine.lastWindow().normalisation_m, 5.0);
  expectExactUpToWindowSim3(frames, prediction, engine.lastWindow());
}

}  // namespace
}  // namespace carve::stream
