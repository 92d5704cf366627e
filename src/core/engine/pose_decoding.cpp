#include "carve_ros/core/engine/pose_decoding.h"

#include <string>

#include <ATen/ATen.h>

#include "carve_ros/core/common/error.h"

namespace carve::engine {

DecodedCameras decodePoseEncoding(const at::Tensor& pose_enc, int height_px, int width_px) {
  if (pose_enc.dim() < 1 || pose_enc.size(-1) != 9) {
    throw Error("pose encoding: expected [..., 9], got " + std::to_string(pose_enc.dim()) +
                " dims with last size " +
                (pose_enc.dim() ? std::to_string(pose_enc.size(-1)) : std::string("-")));
  }
  if (height_px <= 0 || width_px <= 0) {
    throw Error("pose encoding: image size must be positive, got " + std::to_string(width_px) +
                "x" + std::to_string(height_px));
  }
  const at::Tensor p = pose_enc.to(at::kDouble);
  const at::Tensor t = p.narrow(-1, 0, 3);
  const at::Tensor x = p.select(-1, 3), y = p.select(-1, 4), z = p.select(-1, 5),
                   w = p.select(-1, 6);
  // 2 / |q|^2 makes the matrix a rotation for any non-zero quaternion.
  const at::Tensor s = 2.0 / (x * x + y * y + z * z + w * w);
  const at::Tensor r =
      at::stack({1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w),
                 s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w),
                 s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)},
                -1);
  auto matrix_shape = p.sizes().vec();
  matrix_shape.back() = 3;
  matrix_shape.push_back(3);
  const at::Tensor rotation = r.reshape(matrix_shape);
  DecodedCameras out;
  out.extrinsic = at::cat({rotation, t.unsqueeze(-1)}, -1).to(at::kFloat);

  const double h = height_px;
  const double wd = width_px;
  const at::Tensor fy = (h / 2.0) / at::tan(p.select(-1, 7) / 2.0);
  const at::Tensor fx = (wd / 2.0) / at::tan(p.select(-1, 8) / 2.0);
  at::Tensor k = at::zeros(matrix_shape, p.options());
  k.select(-1, 0).select(-1, 0).copy_(fx);
  k.select(-1, 1).select(-1, 1).copy_(fy);
  k.select(-1, 2).select(-1, 0).fill_(wd / 2.0);
  k.select(-1, 2).select(-1, 1).fill_(h / 2.0);
  k.select(-1, 2).select(-1, 2).fill_(1.0);
  out.intrinsic = k.to(at::kFloat);
  return out;
}

at::Tensor unprojectDepth(const at::Tensor& depth, const at::Tensor& extrinsic,
                          const at::Tensor& intrinsic) {
  at::Tensor d = depth;
  if (d.dim() == 4 && d.size(3) == 1) d = d.squeeze(3);
  if (d.dim() != 3) {
    throw Error("unprojectDepth: depth must be [S,H,W,1] or [S,H,W], got " +
                std::to_string(depth.dim()) + " dims");
  }
  const std::int64_t frames = d.size(0);
  if (extrinsic.dim() != 3 || extrinsic.size(0) != frames || extrinsic.size(1) != 3 ||
      extrinsic.size(2) != 4 || intrinsic.dim() != 3 || intrinsic.size(0) != frames ||
      intrinsic.size(1) != 3 || intrinsic.size(2) != 3) {
    throw Error("unprojectDepth: expected extrinsic [" + std::to_string(frames) +
                ",3,4] and intrinsic [" + std::to_string(frames) + ",3,3]");
  }
  const auto options = d.options().dtype(at::kDouble);
  d = d.to(at::kDouble);
  const at::Tensor e = extrinsic.to(d.device(), at::kDouble);
  const at::Tensor k = intrinsic.to(d.device(), at::kDouble);
  const auto view = [&](const at::Tensor& v) { return v.reshape({frames, 1, 1}); };
  const at::Tensor fx = view(k.select(1, 0).select(1, 0));
  const at::Tensor fy = view(k.select(1, 1).select(1, 1));
  const at::Tensor cx = view(k.select(1, 0).select(1, 2));
  const at::Tensor cy = view(k.select(1, 1).select(1, 2));
  const at::Tensor u = at::arange(d.size(2), options).reshape({1, 1, -1});
  const at::Tensor v = at::arange(d.size(1), options).reshape({1, -1, 1});
  const at::Tensor points_C = at::stack({(u - cx) * d / fx, (v - cy) * d / fy, d}, -1);
  const at::Tensor rotation = e.narrow(2, 0, 3).unsqueeze(1);      // [S,1,3,3]
  const at::Tensor t = e.select(2, 3).reshape({frames, 1, 1, 3});  // [S,1,1,3]
  // Row vectors: X_W^T = (X_C - t)^T R.
  return at::matmul(points_C - t, rotation).to(at::kFloat);
}

}  // namespace carve::engine
