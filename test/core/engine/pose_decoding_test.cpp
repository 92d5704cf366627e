#include "carve_ros/core/engine/pose_decoding.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/safetensors.h"
#include "carve_ros/core/engine/weights.h"
#include "test_support.h"

namespace carve::engine {
namespace {

// The parity tolerance: 1e-3 * max|expected| + 1e-5.
void expectClose(const at::Tensor& got, const at::Tensor& expected, const std::string& name) {
  ASSERT_EQ(got.sizes(), expected.sizes()) << name;
  const double scale = expected.abs().max().item<double>();
  const double error = (got.to(at::kDouble) - expected.to(at::kDouble)).abs().max().item<double>();
  std::cout << name << ": max |error| = " << error << " (max |expected| " << scale << ")\n";
  EXPECT_LE(error, 1e-3 * scale + 1e-5) << name;
}

TEST(PoseDecoding, IdentityQuaternionAndKnownFov) {
  const double fov_v = 2.0 * std::atan(196.0 / 300.0);  // H/2 = 196 -> fy = 300
  const double fov_h = 2.0 * std::atan(259.0 / 400.0);  // W/2 = 259 -> fx = 400
  const at::Tensor enc =
      at::tensor({1.0, -2.0, 3.0, 0.0, 0.0, 0.0, 1.0, fov_v, fov_h}, at::kFloat).reshape({1, 9});
  const DecodedCameras cams = decodePoseEncoding(enc, 392, 518);
  ASSERT_EQ(cams.extrinsic.sizes(), (std::vector<std::int64_t>{1, 3, 4}));
  ASSERT_EQ(cams.intrinsic.sizes(), (std::vector<std::int64_t>{1, 3, 3}));
  const at::Tensor expected_e =
      at::tensor({1, 0, 0, 1, 0, 1, 0, -2, 0, 0, 1, 3}, at::kFloat).reshape({1, 3, 4});
  EXPECT_TRUE(at::allclose(cams.extrinsic, expected_e, 0, 1e-6));
  const at::Tensor expected_k =
      at::tensor({400, 0, 259, 0, 300, 196, 0, 0, 1}, at::kFloat).reshape({1, 3, 3});
  EXPECT_TRUE(at::allclose(cams.intrinsic, expected_k, 1e-5, 1e-4)) << cams.intrinsic;
}

TEST(PoseDecoding, QuaternionIsXyzwAndNormalised) {
  // 90 degrees about z, scaled by 2: (0, 0, sin 45, cos 45) * 2.
  const double h = std::sqrt(0.5) * 2.0;
  const at::Tensor enc = at::tensor({0.0, 0.0, 0.0, 0.0, 0.0, h, h, 1.0, 1.0}).reshape({1, 9});
  const at::Tensor r = decodePoseEncoding(enc, 10, 10).extrinsic[0].narrow(1, 0, 3);
  const at::Tensor expected = at::tensor({0, -1, 0, 1, 0, 0, 0, 0, 1}, at::kFloat).reshape({3, 3});
  EXPECT_TRUE(at::allclose(r, expected, 0, 1e-6)) << r;
  EXPECT_THROW(decodePoseEncoding(at::zeros({2, 8}), 10, 10), Error);
}

TEST(PoseDecoding, UnprojectsThroughTheCamera) {
  // Camera at world (0, 0, -2) looking along +z: t = -R c = (0, 0, 2).
  const at::Tensor e =
      at::tensor({1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 2}, at::kFloat).reshape({1, 3, 4});
  const at::Tensor k = at::tensor({100, 0, 2, 0, 50, 1, 0, 0, 1}, at::kFloat).reshape({1, 3, 3});
  const at::Tensor depth = at::full({1, 3, 5, 1}, 4.0);
  const at::Tensor points = unprojectDepth(depth, e, k);
  ASSERT_EQ(points.sizes(), (std::vector<std::int64_t>{1, 3, 5, 3}));
  // Pixel (u=4, v=0): x = (4-2)*4/100 = 0.08, y = (0-1)*4/50 = -0.08, z = 4 - 2 = 2.
  EXPECT_NEAR(points[0][0][4][0].item<double>(), 0.08, 1e-6);
  EXPECT_NEAR(points[0][0][4][1].item<double>(), -0.08, 1e-6);
  EXPECT_NEAR(points[0][0][4][2].item<double>(), 2.0, 1e-6);
}

TEST(PoseDecoding, FixtureParity) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  const auto file = SafetensorsFile::open((dir / "expected.safetensors").string());
  const at::Tensor pose_enc = toTensor(file.tensor("pose_enc"));
  const at::Tensor depth = toTensor(file.tensor("depth"));
  const DecodedCameras cams = decodePoseEncoding(pose_enc, static_cast<int>(depth.size(1)),
                                                 static_cast<int>(depth.size(2)));
  expectClose(cams.extrinsic, toTensor(file.tensor("extrinsic")), "extrinsic");
  expectClose(cams.intrinsic, toTensor(file.tensor("intrinsic")), "intrinsic");
  expectClose(unprojectDepth(depth, cams.extrinsic, cams.intrinsic),
              toTensor(file.tensor("unprojected_points")), "unprojected_points");
}

}  // namespace
}  // namespace carve::engine
