#pragma once

#include <ATen/core/Tensor.h>

namespace carve::engine {

struct DecodedCameras {
  at::Tensor extrinsic;  // [..., 3, 4] camera-from-world [R|t], OpenCV axes, float32
  at::Tensor intrinsic;  // [..., 3, 3] pixels of the network input, float32
};

// VGGT's "absT_quaR_FoV" pose encoding [..., 9] = (t xyz, quaternion x y z w, fov_v, fov_h)
// -> cameras, as the reference's pose_encoding_to_extri_intri: R from the (not necessarily
// unit) quaternion, fy = (H/2) / tan(fov_v/2), fx = (W/2) / tan(fov_h/2), principal point
// (W/2, H/2). Computed in float64.
DecodedCameras decodePoseEncoding(const at::Tensor& pose_enc, int height_px, int width_px);

// Depth [S,H,W,1] or [S,H,W] -> points [S,H,W,3] in the world frame (frame 0's camera) through
// each frame's camera, as the reference's unproject_depth_map_to_point_map: pixel (u, v) at
// integer coordinates, X_C = ((u-cx) d/fx, (v-cy) d/fy, d), X_W = R^T (X_C - t). No masking.
// Computed in float64, returned as float32 on the depth's device.
at::Tensor unprojectDepth(const at::Tensor& depth, const at::Tensor& extrinsic,
                          const at::Tensor& intrinsic);

}  // namespace carve::engine
