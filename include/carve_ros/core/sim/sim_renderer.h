#pragma once

#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/lens_distortion.h"
#include "carve_ros/core/geometry/pinhole_camera.h"
#include "carve_ros/core/sim/sim_scene.h"

namespace carve::sim {

// One rendered view.
struct SimImage {
  cv::Mat rgb;         // CV_8UC3, RGB order
  cv::Mat depth_m;     // CV_32FC1 z-depth in metres (REP 118), NaN where no surface is hit
  cv::Mat surface_id;  // CV_32SC1, SimScene surface id of the centre ray, -1 = none; empty
                       // unless Config::surface_ids
};

// Ray casts a SimScene through a pinhole camera: one ray per pixel centre for depth and
// surface id, supersample x supersample rays per pixel averaged for rgb. Rows are shared out
// over threads; the result does not depend on the thread count.
class SimRenderer {
 public:
  struct Config {
    int supersample = 1;      // 1..4 rays per pixel side for rgb
    int threads = 0;          // 0 = one per hardware thread
    bool surface_ids = true;  // also fill SimImage::surface_id
    std::string validate() const;
  };

  SimRenderer(const SimScene& scene, const Config& config);

  // T_W_C maps camera optical-frame points (z forward, x right, y down) into the world.
  // With a lens, pixel (u, v) looks along the ray (x, y, 1) with (x, y) =
  // lens.undistortNormalised(((u - cx) / fx, (v - cy) / fy)): the image is what a camera with
  // pinhole K and that distortion sees; depth_m stays the z-depth of each pixel's own ray.
  // Throws carve::Error for an invalid camera or lens, or a lens without a ray for some pixel.
  SimImage render(const geometry::PinholeCamera& camera, const Eigen::Isometry3d& T_W_C,
                  const geometry::LensDistortion& lens = {}) const;

  const SimScene& scene() const { return scene_; }

 private:
  SimScene scene_;
  Config config_;
};

}  // namespace carve::sim
