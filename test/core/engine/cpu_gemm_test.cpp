#include "carve_ros/core/engine/cpu_gemm.h"

#include <gtest/gtest.h>

#include <ATen/ATen.h>

namespace carve::engine {
namespace {

TEST(CpuGemm, LinearMatchesATenWithAndWithoutBias) {
  at::manual_seed(21);
  for (const bool bias : {true, false}) {
    torch::nn::Linear layer(torch::nn::LinearOptions(96, 40).bias(bias));
    const at::Tensor x = at::randn({2, 33, 96});
    const at::Tensor expected = at::linear(x.to(at::kDouble), layer->weight.to(at::kDouble),
                                           bias ? layer->bias.to(at::kDouble) : at::Tensor());
    const at::Tensor got = linear(x, layer);
    ASSERT_EQ(got.sizes(), (at::IntArrayRef{2, 33, 40}));
    EXPECT_LT((got.to(at::kDouble) - expected).abs().max().item<double>(), 1e-5) << bias;
  }
}

TEST(CpuGemm, LinearReadsAStridedInput) {
  at::manual_seed(22);
  torch::nn::Linear layer(torch::nn::LinearOptions(64, 16));
  const at::Tensor x = at::randn({5, 128}).narrow(1, 32, 64);  // rows 128 apart
  EXPECT_LT(
      (linear(x, layer) - at::linear(x, layer->weight, layer->bias)).abs().max().item<double>(),
      1e-5);
}

// bf16: float32 accumulation rounded once, so within one bf16 rounding (2^-8 relative) of the
// exact product of the bf16 operands; over several row blocks (16 MiB of float32 output each),
// strided, with and without bias.
TEST(CpuGemm, Bfloat16LinearIsTheProductRoundedOnce) {
  at::manual_seed(24);
  for (const bool bias : {true, false}) {
    torch::nn::Linear layer(torch::nn::LinearOptions(96, 4096).bias(bias));
    layer->to(at::kBFloat16);
    const at::Tensor x = at::randn({2, 1100, 160}).narrow(2, 32, 96).to(at::kBFloat16);
    const at::Tensor got = linear(x, layer);
    ASSERT_EQ(got.scalar_type(), at::kBFloat16);
    ASSERT_EQ(got.sizes(), (at::IntArrayRef{2, 1100, 4096}));
    const at::Tensor exact = at::linear(x.to(at::kDouble), layer->weight.to(at::kDouble),
                                        bias ? layer->bias.to(at::kDouble) : at::Tensor());
    const at::Tensor err = (got.to(at::kDouble) - exact).abs();
    EXPECT_TRUE((err <= exact.abs() * (1.0 / 256) + 1e-5).all().item<bool>())
        << "bias " << bias << ": max error " << err.max().item<double>();
    // The same rounding as LibTorch's own bf16 linear, up to the order of the sums.
    const at::Tensor aten = at::linear(x, layer->weight, layer->bias);
    EXPECT_LT((got.to(at::kFloat) - aten.to(at::kFloat)).abs().max().item<double>(),
              2.0 * aten.to(at::kFloat).abs().max().item<double>() / 256);
  }
}

TEST(CpuGemm, MatricesOfBothDtypes) {
  if (!cpuGemmAvailable()) GTEST_SKIP() << "this LibTorch does not export oneDNN's GEMM";
  at::manual_seed(23);
  const at::Tensor a = at::randn({7, 12}), b = at::randn({5, 12});
  at::Tensor c = at::zeros({7, 5});
  cpuGemm(/*trans_b=*/true, 7, 5, 12, 2.0F, a.data_ptr<float>(), 12, b.data_ptr<float>(), 12, 0.0F,
          c.data_ptr<float>(), 5);
  EXPECT_LT((c - 2.0 * at::mm(a, b.t())).abs().max().item<double>(), 1e-5);
  const at::Tensor ab = a.to(at::kBFloat16), bb = b.t().contiguous().to(at::kBFloat16);
  at::Tensor cb = at::ones({7, 5});
  cpuGemm(false, 7, 5, 12, 1.0F, ab.data_ptr<c10::BFloat16>(), 12, bb.data_ptr<c10::BFloat16>(), 5,
          1.0F, cb.data_ptr<float>(), 5);  // beta 1: accumulates into the ones
  const at::Tensor expected = at::mm(ab.to(at::kFloat), bb.to(at::kFloat)) + 1.0;
  EXPECT_LT((cb - expected).abs().max().item<double>(), 1e-4);
}

}  // namespace
}  // namespace carve::engine
