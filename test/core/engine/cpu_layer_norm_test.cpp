#include "carve_ros/core/engine/cpu_layer_norm.h"

#include <gtest/gtest.h>

#include <ATen/ATen.h>

namespace carve::engine {
namespace {

torch::nn::LayerNorm randomNorm(int64_t c, double eps) {
  torch::nn::LayerNorm norm(torch::nn::LayerNormOptions({c}).eps(eps));
  at::NoGradGuard no_grad;
  norm->weight.copy_(at::randn({c}) * 0.1 + 1.0);
  norm->bias.copy_(at::randn({c}) * 0.1);
  return norm;
}

TEST(CpuLayerNorm, Bf16MatchesFloat32OnStridedHeads) {
  at::manual_seed(11);
  // q heads as the attention layers take them: a permuted view of the qkv projection.
  const at::Tensor qkv = at::randn({2, 37, 3, 4, 64}).mul_(3.0).add_(0.5).to(at::kBFloat16);
  const at::Tensor q = qkv.permute({2, 0, 3, 1, 4})[0];  // [2,4,37,64], rows 3*4*64 apart
  ASSERT_FALSE(q.is_contiguous());
  torch::nn::LayerNorm norm = randomNorm(64, 1e-5);
  norm->to(at::kBFloat16);
  torch::nn::LayerNorm norm_f32 = randomNorm(64, 1e-5);
  {
    at::NoGradGuard no_grad;
    norm_f32->weight.copy_(norm->weight);
    norm_f32->bias.copy_(norm->bias);
  }
  const at::Tensor expected = norm_f32->forward(q.to(at::kFloat).contiguous());
  const at::Tensor got = layerNorm(q, norm);
  ASSERT_EQ(got.scalar_type(), at::kBFloat16);
  ASSERT_EQ(got.sizes(), q.sizes());
  EXPECT_TRUE(got.is_contiguous());
  // One bf16 rounding of the result (2^-8 relative) and bf16 weights.
  const double err = (got.to(at::kFloat) - expected).abs().max().item<double>();
  EXPECT_LT(err, 0.05) << err;
}

TEST(CpuLayerNorm, Bf16StridedInputReadsTheRightRows) {
  at::manual_seed(12);
  const at::Tensor x = at::randn({3, 10, 1024}).to(at::kBFloat16);
  const at::Tensor strided = x.narrow(1, 2, 5);  // rows with a gap between the batches
  torch::nn::LayerNorm norm = randomNorm(1024, 1e-6);
  norm->to(at::kBFloat16);
  const at::Tensor got = layerNorm(strided, norm);
  const at::Tensor rows = layerNorm(strided.contiguous(), norm);
  EXPECT_TRUE(at::equal(got, rows));
}

TEST(CpuLayerNorm, Float32IsTheModulesOwn) {
  at::manual_seed(13);
  const at::Tensor x = at::randn({2, 9, 32});
  torch::nn::LayerNorm norm = randomNorm(32, 1e-5);
  EXPECT_TRUE(at::equal(layerNorm(x, norm), norm->forward(x)));
}

}  // namespace
}  // namespace carve::engine
