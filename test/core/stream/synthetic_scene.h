#pragma once

// Synthetic windows "as the network reports them", built from known geometry: a camera moving
// inside a textured box room, each window in its own frame (first camera, normalised scale)
// under an extra random Sim(3), with optional depth noise, gross outliers (with confidence as
// good as the inliers'), pose noise and FoV error.

#include <cmath>
#include <map>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/common/frame.h"
#include "carve_ros/core/engine/window_prediction.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/sim3.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/stream/window_engine.h"

namespace carve::stream::testing {

struct Corruption {
  double depth_noise = 0.0;       // relative, Gaussian per pixel
  double outlier_fraction = 0.0;  // pixels whose depth is replaced by a random value
  double trans_noise = 0.0;       // metres (before window scaling), per frame
  double rot_noise_deg = 0.0;     // per frame
  double fov_error = 0.0;         // relative focal error per window (uniform +-)
  bool random_sim3 = true;
};

class SyntheticScene {
 public:
  SyntheticScene(int width = 128, int height = 96) {
    camera_ =
        geometry::PinholeCamera{0.8 * width, 0.8 * width, 0.5 * width, 0.5 * height, width, height};
  }

  const geometry::PinholeCamera& camera() const { return camera_; }

  // A smooth path inside the room [-3,3] x [-2,2] x [-3,5] looking around +z.
  Eigen::Isometry3d pose(int k) const {
    const double s = 0.05 * k;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(1.2 * std::sin(s), 0.3 * std::sin(2.1 * s), 0.8 * s - 1.0);
    T.linear() = geometry::rotationFromAxisAngle(
        Eigen::Vector3d(0.15 * std::sin(1.3 * s), 0.6 * std::sin(0.7 * s), 0.05 * s));
    return T;
  }

  // Exact depth of the box room from pose k.
  cv::Mat depth(int k) const {
    const Eigen::Isometry3d T = pose(k);
    const Eigen::Vector3d lo(-3, -2, -3), hi(3, 2, 5);
    cv::Mat d(camera_.height, camera_.width, CV_32FC1);
    for (int v = 0; v < camera_.height; ++v) {
      for (int u = 0; u < camera_.width; ++u) {
        const Eigen::Vector3d ray_C = camera_.ray(u, v);
        const Eigen::Vector3d dir = T.linear() * ray_C;
        const Eigen::Vector3d o = T.translation();
        double t = 1e9;
        for (int a = 0; a < 3; ++a) {
          if (dir[a] > 1e-12) t = std::min(t, (hi[a] - o[a]) / dir[a]);
          if (dir[a] < -1e-12) t = std::min(t, (lo[a] - o[a]) / dir[a]);
        }
        d.at<float>(v, u) = static_cast<float>(t);  // ray z = 1, so t is the depth
      }
    }
    return d;
  }

  Frame frame(int k) const {
    Frame f;
    f.index = k;
    f.stamp_ns = static_cast<std::int64_t>(k) * 33'000'000;
    f.name = "synthetic/" + std::to_string(k);
    f.rgb = cv::Mat(camera_.height, camera_.width, CV_8UC3, cv::Scalar(128, 128, 128));
    f.ground_truth.T_W_C = pose(k);
    f.ground_truth.camera = camera_;
    return f;
  }

  // The window over frames `ks`, with the window-local frame the network would use (first
  // camera, mean distance 1), then a random Sim(3). S_L_W_out: the world -> window transform.
  engine::WindowPrediction window(const std::vector<int>& ks, const Corruption& c,
                                  std::mt19937& rng, geometry::Sim3* S_L_W_out = nullptr) const {
    std::normal_distribution<double> gauss(0.0, 1.0);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    std::vector<cv::Mat> depths;
    double dist_sum = 0.0;
    int dist_n = 0;
    for (int k : ks) {
      depths.push_back(depth(k));
      dist_sum += cv::mean(depths.back())[0];
      ++dist_n;
    }
    geometry::Sim3 S_L_W = geometry::Sim3::fromIsometry(pose(ks.front()).inverse());
    S_L_W = geometry::Sim3{1.0 / (dist_sum / dist_n), Eigen::Matrix3d::Identity(),
                           Eigen::Vector3d::Zero()} *
            S_L_W;
    if (c.random_sim3) {
      geometry::Sim3 r;
      Eigen::Vector3d axis(gauss(rng), gauss(rng), gauss(rng));
      r.R = geometry::rotationFromAxisAngle(axis.normalized() * (M_PI * uni(rng)));
      r.t = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
      r.scale = std::exp(std::log(0.5) + std::log(4.0) * uni(rng));
      S_L_W = r * S_L_W;
    }
    if (S_L_W_out) *S_L_W_out = S_L_W;
    const double focal_error = 1.0 + c.fov_error * (2.0 * uni(rng) - 1.0);
    engine::WindowPrediction pred;
    pred.engine_name = "synthetic";
    pred.inference_ms = 1.0;
    for (std::size_t i = 0; i < ks.size(); ++i) {
      engine::FramePrediction f;
      Eigen::Isometry3d T_W_C = pose(ks[i]);
      Eigen::Vector3d axis(gauss(rng), gauss(rng), gauss(rng));
      T_W_C.linear() =
          T_W_C.linear() *
          geometry::rotationFromAxisAngle(axis * (c.rot_noise_deg * M_PI / 180.0 / std::sqrt(3.0)));
      T_W_C.translation() +=
          Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)) * (c.trans_noise / std::sqrt(3.0));
      const Eigen::Isometry3d T_L_C = S_L_W.applyToPose(T_W_C);
      f.T_C_W = geometry::cameraFromWorldFromPose(T_L_C);
      f.camera = camera_;
      f.camera.fx *= focal_error;
      f.camera.fy *= focal_error;
      cv::Mat d = depths[i] * S_L_W.scale;
      for (int v = 0; v < d.rows; ++v) {
        for (int u = 0; u < d.cols; ++u) {
          float& z = d.at<float>(v, u);
          if (uni(rng) < c.outlier_fraction) {
            z *= static_cast<float>(std::exp(std::log(0.2) + std::log(25.0) * uni(rng)));
          } else {
            z *= static_cast<float>(1.0 + c.depth_noise * gauss(rng));
          }
        }
      }
      f.depth = d;
      f.depth_conf = cv::Mat(d.size(), CV_32FC1, cv::Scalar(5.0f));
      f.world_points = geometry::unprojectDepth(d, f.camera, T_L_C);
      f.world_points_conf = f.depth_conf.clone();
      f.preprocess.original_width = f.preprocess.resized_width = f.preprocess.network_width =
          d.cols;
      f.preprocess.original_height = f.preprocess.resized_height = f.preprocess.network_height =
          d.rows;
      pred.frames.push_back(f);
    }
    return pred;
  }

 private:
  geometry::PinholeCamera camera_;
};

// A WindowEngine replaying the scene: frames are identified by Frame::index.
class SyntheticEngine : public WindowEngine {
 public:
  SyntheticEngine(const SyntheticScene& scene, Corruption corruption, unsigned seed)
      : scene_(scene), corruption_(corruption), rng_(seed) {}

  engine::WindowPrediction predict(const std::vector<Frame>& frames) override {
    std::vector<int> ks;
    for (const Frame& f : frames) ks.push_back(static_cast<int>(f.index));
    ++calls_;
    return scene_.window(ks, corruption_, rng_);
  }
  std::string name() const override { return "synthetic"; }
  int calls() const { return calls_; }

 private:
  const SyntheticScene& scene_;
  Corruption corruption_;
  std::mt19937 rng_;
  int calls_ = 0;
};

}  // namespace carve::stream::testing
