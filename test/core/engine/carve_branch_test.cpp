#include <gtest/gtest.h>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <cstdio>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/attention.h"
#include "test_support.h"
#include "vggt_test_util.h"

namespace carve::engine {
namespace {

// The fixture's VGGT, and a CARVE built from the same config whose shared weights are copied
// from it (the fusion blocks keep their fresh initialisation, gates at carve.gate_init = 0).
struct Pair {
  Vggt vggt{nullptr};
  Vggt carve{nullptr};
};

Pair makePair(const std::filesystem::path& fixture) {
  Pair p;
  ModelConfig config;
  p.vggt = test::loadFixtureModel(fixture, &config);
  config.architecture = "carve";
  config.carve.enabled = true;
  config.carve.num_heads = config.aggregator.num_heads;
  p.carve = Vggt(config);
  const int copied = test::copyParameters(*p.vggt, *p.carve);
  EXPECT_EQ(static_cast<size_t>(copied), p.vggt->named_parameters().size());
  return p;
}

TEST(CarveBranch, GatesAtZeroReproducePlainVggt) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny/weights.safetensors");
  at::set_num_threads(2);
  Pair p = makePair(dir.parent_path());
  const at::Tensor images =
      test::fixtureTensor(dir.parent_path() / "inputs.safetensors", "images").narrow(0, 0, 2);
  const int64_t h = images.size(2), w = images.size(3);
  const VggtOutput plain = p.vggt->forward(images);
  const VggtOutput carve = p.carve->forward(images);  // high-res input: bicubic 2x of `images`

  // 1. Tokens and cameras: bit-identical (f_low + 0 * CrossAttn(...) == f_low).
  ASSERT_EQ(carve.tokens.layers.size(), plain.tokens.layers.size());
  for (size_t i = 0; i < plain.tokens.layers.size(); ++i) {
    EXPECT_TRUE(at::equal(carve.tokens.layers[i], plain.tokens.layers[i])) << "layer " << i;
  }
  EXPECT_TRUE(at::equal(carve.pose_enc, plain.pose_enc));

  // 2. Heads: the maps come out at 2x, and the same heads evaluated at the low-res output size
  //    on CARVE's tokens give VGGT's maps exactly.
  EXPECT_EQ(carve.depth.sizes(), (at::IntArrayRef{2, 2 * h, 2 * w, 1}));
  EXPECT_EQ(carve.world_points.sizes(), (at::IntArrayRef{2, 2 * h, 2 * w, 3}));
  EXPECT_EQ(carve.world_points_conf.sizes(), (at::IntArrayRef{2, 2 * h, 2 * w}));
  {
    at::NoGradGuard no_grad;
    auto [depth, depth_conf] = p.carve->depth_head->forward(carve.tokens, h, w, h, w);
    auto [points, points_conf] = p.carve->point_head->forward(carve.tokens, h, w, h, w);
    EXPECT_TRUE(at::equal(depth, plain.depth));
    EXPECT_TRUE(at::equal(depth_conf, plain.depth_conf));
    EXPECT_TRUE(at::equal(points, plain.world_points));
    EXPECT_TRUE(at::equal(points_conf, plain.world_points_conf));
  }

  // 3. The 2x depth is not VGGT's depth resampled (the last 3x3 conv sees half the image extent
  //    at 2x), but it is the same prediction: averaged over 2x2 blocks it stays within 5% of
  //    VGGT's depth magnitude.
  const at::Tensor pooled = at::avg_pool2d(carve.depth.squeeze(-1).unsqueeze(1), {2, 2}).squeeze(1);
  const double pooled_err = (pooled - plain.depth.squeeze(-1)).abs().max().item<double>();
  const double magnitude = plain.depth.abs().max().item<double>();
  std::printf("  2x depth pooled vs VGGT: max abs err %.3e (max depth %.3e)\n", pooled_err,
              magnitude);
  EXPECT_LT(pooled_err, 0.05 * magnitude);
}

TEST(CarveBranch, NonzeroGateChangesTheOutputs) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny/weights.safetensors");
  at::set_num_threads(2);
  Pair p = makePair(dir.parent_path());
  const at::Tensor images =
      test::fixtureTensor(dir.parent_path() / "inputs.safetensors", "images").narrow(0, 0, 2);
  const VggtOutput before = p.carve->forward(images);
  {
    at::NoGradGuard no_grad;
    p.carve->aggregator->highres_fusion[0]->gate.fill_(0.5);
  }
  const VggtOutput after = p.carve->forward(images);
  const double token_change =
      (after.tokens.layers[0] - before.tokens.layers[0]).abs().max().item<double>();
  const double pose_change = (after.pose_enc - before.pose_enc).abs().max().item<double>();
  const double depth_change = (after.depth - before.depth).abs().max().item<double>();
  std::printf("  gate 0.5: token change %.3e, pose change %.3e, depth change %.3e\n", token_change,
              pose_change, depth_change);
  EXPECT_GT(token_change, 1e-3);
  EXPECT_GT(pose_change, 1e-6);
  EXPECT_GT(depth_change, 1e-6);
}

// The block's formula written with the modules' own forward() and the textbook attention.
at::Tensor plainFusion(HighresFusionBlock& block, const at::Tensor& low, const at::Tensor& high,
                       int64_t heads) {
  const int64_t frames = low.size(0), nl = low.size(1), nh = high.size(1), dim = low.size(2);
  const at::Tensor q = block->q->forward(block->norm_q->forward(low))
                           .view({frames, nl, heads, dim / heads})
                           .transpose(1, 2);
  const at::Tensor kv = block->kv->forward(block->norm_kv->forward(high))
                            .view({frames, nh, 2, heads, dim / heads})
                            .permute({2, 0, 3, 1, 4});
  const at::Tensor fused =
      naiveAttention(q, kv[0], kv[1]).transpose(1, 2).reshape({frames, nl, dim});
  return low + block->gate * block->proj->forward(fused);
}

TEST(CarveBranch, FusionBlockIsItsFormulaInFloat32AndBfloat16) {
  at::manual_seed(3);
  at::NoGradGuard no_grad;
  const int64_t dim = 64, heads = 4;
  HighresFusionBlock block(dim, heads, 0.0);
  for (auto& p : block->parameters()) p.copy_(at::randn_like(p) * 0.2);
  block->gate.fill_(0.7);
  const at::Tensor low = at::randn({2, 12, dim});
  const at::Tensor high = at::randn({2, 40, dim});
  const at::Tensor expected = plainFusion(block, low, high, heads);
  const double fp32_error = (block->forward(low, high) - expected).abs().max().item<double>();
  block->to(at::kBFloat16);
  const at::Tensor bf16 =
      block->forward(low.to(at::kBFloat16), high.to(at::kBFloat16)).to(at::kFloat);
  const double bf16_error = (bf16 - expected).abs().max().item<double>();
  const double scale = expected.abs().max().item<double>();
  std::printf("  fusion block: max |error| fp32 %.2e, bf16 %.2e (max |output| %.2f)\n", fp32_error,
              bf16_error, scale);
  EXPECT_LT(fp32_error, 1e-5 * scale);
  EXPECT_LT(bf16_error, 0.05 * scale);  // bf16 keeps 8 bits of mantissa
  EXPECT_GT(bf16_error, 0.0);           // it did run in bf16
}

TEST(CarveBranch, RejectsAMisshapenHighresInput) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny/weights.safetensors");
  Pair p = makePair(dir.parent_path());
  const at::Tensor images = at::rand({1, 3, 28, 42});
  EXPECT_THROW(p.carve->forward(images, at::rand({1, 3, 28, 42})), Error);
  const VggtOutput out = p.carve->forward(images, at::rand({1, 3, 56, 84}));
  EXPECT_EQ(out.depth.sizes(), (at::IntArrayRef{1, 56, 84, 1}));
}

}  // namespace
}  // namespace carve::engine
