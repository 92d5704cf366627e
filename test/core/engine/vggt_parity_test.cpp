#include <gtest/gtest.h>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <cstdio>

#include "carve_ros/core/common/error.h"
#include "test_support.h"
#include "vggt_test_util.h"

namespace carve::engine {
namespace {

// Checks |got - expected| <= 1e-3 * max|expected| + 1e-5 everywhere and prints the error.
void expectClose(const std::string& name, const at::Tensor& got, const at::Tensor& expected) {
  ASSERT_TRUE(got.defined()) << name;
  ASSERT_EQ(got.sizes(), expected.sizes()) << name;
  const at::Tensor g = got.to(at::kDouble), e = expected.to(at::kDouble);
  const double max_abs = e.abs().max().item<double>();
  const double err = (g - e).abs().max().item<double>();
  const double tol = 1e-3 * max_abs + 1e-5;
  std::printf("  %-20s max|expected| %.4e  max abs err %.3e  (tolerance %.3e)\n", name.c_str(),
              max_abs, err, tol);
  EXPECT_LE(err, tol) << name;
}

TEST(VggtParity, MatchesTheReferenceOnTheTinyFixture) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny/weights.safetensors");
  const auto fixture = dir.parent_path();
  at::set_num_threads(2);
  Vggt model = test::loadFixtureModel(fixture);
  const at::Tensor images = test::fixtureTensor(fixture / "inputs.safetensors", "images");
  const VggtOutput out = model->forward(images);
  const auto expected = fixture / "expected.safetensors";
  ASSERT_EQ(out.tokens.layers.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    const std::string name = "aggregator.layer" + std::to_string(i);
    expectClose(name, out.tokens.layers[i], test::fixtureTensor(expected, name));
  }
  expectClose("pose_enc", out.pose_enc, test::fixtureTensor(expected, "pose_enc"));
  expectClose("depth", out.depth, test::fixtureTensor(expected, "depth"));
  expectClose("depth_conf", out.depth_conf, test::fixtureTensor(expected, "depth_conf"));
  expectClose("world_points", out.world_points, test::fixtureTensor(expected, "world_points"));
  expectClose("world_points_conf", out.world_points_conf,
              test::fixtureTensor(expected, "world_points_conf"));
}

TEST(VggtParity, Bfloat16BackboneStaysNearFloat32) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny/weights.safetensors");
  const auto fixture = dir.parent_path();
  at::set_num_threads(2);
  Vggt model = test::loadFixtureModel(fixture);
  const at::Tensor images =
      test::fixtureTensor(fixture / "inputs.safetensors", "images").narrow(0, 0, 2);
  const VggtOutput fp32 = model->forward(images);
  model->setBackboneDtype(at::kBFloat16);
  EXPECT_EQ(model->aggregator->camera_token.scalar_type(), at::kBFloat16);
  EXPECT_EQ(model->depth_head->norm->weight.scalar_type(), at::kFloat);  // heads stay fp32
  const VggtOutput bf16 = model->forward(images);
  EXPECT_EQ(bf16.depth.scalar_type(), at::kFloat);
  // bf16 has an 8-bit mantissa: a few percent of the range, not float rounding.
  const double depth_err = (bf16.depth - fp32.depth).abs().max().item<double>();
  const double pose_err = (bf16.pose_enc - fp32.pose_enc).abs().max().item<double>();
  std::printf("  bf16 vs fp32: depth %.3e, pose_enc %.3e\n", depth_err, pose_err);
  EXPECT_LT(depth_err, 0.05 * fp32.depth.abs().max().item<double>());
  EXPECT_LT(pose_err, 0.05 * fp32.pose_enc.abs().max().item<double>());
}

TEST(VggtParity, Fp16OnCpuIsAClearError) {
  ModelConfig config = ModelConfig::fromJson(R"({
    "encoder": {"embed_dim": 32, "depth": 1, "num_heads": 2},
    "aggregator": {"embed_dim": 32, "depth": 2, "num_heads": 2},
    "camera_head": {"dim_in": 64, "trunk_depth": 1, "num_heads": 2},
    "depth_head": {"features": 16, "out_channels": [8, 8, 16, 16], "intermediate_layer_idx": [0, 1, 1, 1]},
    "point_head": {"features": 16, "out_channels": [8, 8, 16, 16], "intermediate_layer_idx": [0, 1, 1, 1]}})");
  Vggt model(config);
  try {
    model->setBackboneDtype(at::kHalf);
    FAIL() << "fp16 on CPU must throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("fp16"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parseBackboneDtype("fp64"), Error);
  EXPECT_EQ(parseBackboneDtype("bf16"), at::kBFloat16);
}

}  // namespace
}  // namespace carve::engine
