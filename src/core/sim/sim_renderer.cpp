#include "carve_ros/core/sim/sim_renderer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <sstream>
#include <thread>
#include <vector>

#include "carve_ros/core/common/error.h"

namespace carve::sim {

std::string SimRenderer::Config::validate() const {
  std::ostringstream error;
  if (supersample < 1 || supersample > 4) {
    error << "sim renderer supersample: expected 1..4, got " << supersample;
  } else if (threads < 0 || threads > 256) {
    error << "sim renderer threads: expected 0..256 (0 = all hardware threads), got " << threads;
  }
  return error.str();
}

SimRenderer::SimRenderer(const SimScene& scene, const Config& config)
    : scene_(scene), config_(config) {
  const std::string error = config.validate();
  if (!error.empty()) throw Error(error);
}

SimImage SimRenderer::render(const geometry::PinholeCamera& camera, const Eigen::Isometry3d& T_W_C,
                             const geometry::LensDistortion& lens) const {
  if (!camera.valid()) {
    std::ostringstream msg;
    msg << "sim render: expected a valid camera (fx, fy, width, height > 0), got fx=" << camera.fx
        << " fy=" << camera.fy << " " << camera.width << "x" << camera.height;
    throw Error(msg.str());
  }
  lens.check("sim render lens");
  const bool distorted = !lens.isIdentity();
  SimImage image;
  image.rgb.create(camera.height, camera.width, CV_8UC3);
  image.depth_m.create(camera.height, camera.width, CV_32FC1);
  if (config_.surface_ids) image.surface_id.create(camera.height, camera.width, CV_32SC1);

  const Eigen::Matrix3d R_W_C = T_W_C.linear();
  const Eigen::Vector3d origin_W = T_W_C.translation();
  const int n = config_.supersample;
  const double inv_fx = 1.0 / camera.fx, inv_fy = 1.0 / camera.fy;

  // The camera-frame ray (z = 1) of pixel position (u, v); false if the lens has none.
  auto rayOf = [&](double u, double v, Eigen::Vector3d& d_C) {
    const Eigen::Vector2d xy_d((u - camera.cx) * inv_fx, (v - camera.cy) * inv_fy);
    if (!distorted) {
      d_C = Eigen::Vector3d(xy_d.x(), xy_d.y(), 1.0);
      return true;
    }
    double residual = 0.0;
    const Eigen::Vector2d xy = lens.undistortNormalised(xy_d, &residual);
    d_C = Eigen::Vector3d(xy.x(), xy.y(), 1.0);
    return residual < geometry::LensDistortion::kInverseTolerance;
  };
  std::atomic<int> rayless{0};  // pixels the lens has no ray for (an invalid lens for the image)

  // Footprint of one pixel on the surface: the basis of the texture band limit.
  auto footprint = [&](const SimHit& hit, const Eigen::Vector3d& d_C, const Eigen::Vector3d& d_W) {
    const double cos_incidence = std::abs(hit.normal_W.dot(d_W)) / d_W.norm();
    return hit.distance_m / (camera.fx * d_C.squaredNorm()) /
           std::sqrt(std::max(cos_incidence, 0.05));
  };

  auto renderRow = [&](int v) {
    auto* rgb = image.rgb.ptr<cv::Vec3b>(v);
    auto* depth = image.depth_m.ptr<float>(v);
    auto* surface = config_.surface_ids ? image.surface_id.ptr<std::int32_t>(v) : nullptr;
    for (int u = 0; u < camera.width; ++u) {
      Eigen::Vector3d d_C;
      if (!rayOf(u, v, d_C)) ++rayless;
      const Eigen::Vector3d d_W = R_W_C * d_C;
      const auto hit = scene_.raycast(origin_W, d_W);
      Eigen::Vector3f colour = Eigen::Vector3f::Zero();
      if (hit) {
        depth[u] = static_cast<float>(hit->distance_m / d_C.norm());  // z-depth, not range
      } else {
        depth[u] = std::numeric_limits<float>::quiet_NaN();
      }
      if (surface) surface[u] = hit ? hit->surface_id : -1;
      if (n == 1) {
        if (hit) colour = scene_.shade(*hit, footprint(*hit, d_C, d_W));
      } else {
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j < n; ++j) {
            const double su = u + (j + 0.5) / n - 0.5, sv = v + (i + 0.5) / n - 0.5;
            Eigen::Vector3d s_C;
            if (!rayOf(su, sv, s_C)) ++rayless;
            const Eigen::Vector3d s_W = R_W_C * s_C;
            const auto sub = scene_.raycast(origin_W, s_W);
            if (sub) colour += scene_.shade(*sub, footprint(*sub, s_C, s_W) / n);
          }
        }
        colour /= static_cast<float>(n * n);
      }
      for (int c = 0; c < 3; ++c) {
        rgb[u][c] = static_cast<unsigned char>(255.0f * std::clamp(colour[c], 0.0f, 1.0f) + 0.5f);
      }
    }
  };

  int threads =
      config_.threads > 0 ? config_.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, std::max(1, camera.height / 4));
  std::atomic<int> next_row{0};
  auto worker = [&] {
    for (int v = next_row++; v < camera.height; v = next_row++) renderRow(v);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& thread : pool) thread.join();
  if (rayless > 0) {
    throw Error("sim render: lens " + std::string(geometry::LensDistortion::modelName(lens.model)) +
                " has no undistorted ray for " + std::to_string(rayless.load()) +
                " pixel positions (it folds over inside the image); expected a lens invertible "
                "over the whole image");
  }
  return image;
}

}  // namespace carve::sim
