#include "carve_ros/core/engine/attention.h"

#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include "carve_ros/core/common/error.h"

namespace carve::engine {
namespace {

struct Case {
  int64_t batch, heads, nq, nk, dim;
};

TEST(Attention, TiledEqualsNaiveOnRandomInputs) {
  at::manual_seed(7);
  // Sizes straddle the tile size (attentionTileRows) and include a single query and key.
  const Case cases[] = {{1, 1, 1, 1, 8},        {2, 3, 17, 29, 16},    {1, 4, 600, 600, 64},
                        {2, 2, 1041, 1041, 32}, {1, 2, 300, 5000, 64}, {3, 1, 513, 77, 8}};
  for (const Case& c : cases) {
    const at::Tensor q = at::randn({c.batch, c.heads, c.nq, c.dim});
    const at::Tensor k = at::randn({c.batch, c.heads, c.nk, c.dim});
    const at::Tensor v = at::randn({c.batch, c.heads, c.nk, c.dim});
    const at::Tensor tiled = attention(q, k, v);
    const at::Tensor naive =
        naiveAttention(q.to(at::kDouble), k.to(at::kDouble), v.to(at::kDouble));
    ASSERT_EQ(tiled.sizes(), q.sizes());
    const double err = (tiled.to(at::kDouble) - naive).abs().max().item<double>();
    EXPECT_LT(err, 1e-5) << "B=" << c.batch << " H=" << c.heads << " Nq=" << c.nq << " Nk=" << c.nk
                         << " D=" << c.dim;
  }
}

TEST(Attention, AcceptsNonContiguousInputs) {
  at::manual_seed(3);
  const at::Tensor qkv = at::randn({2, 50, 3, 4, 16}).permute({2, 0, 3, 1, 4});  // as the layers do
  const at::Tensor out = attention(qkv[0], qkv[1], qkv[2]);
  const at::Tensor ref = naiveAttention(qkv[0], qkv[1], qkv[2]);
  EXPECT_LT((out - ref).abs().max().item<double>(), 1e-5);
}

TEST(Attention, Bfloat16StaysCloseToFloat) {
  at::manual_seed(5);
  const at::Tensor q = at::randn({1, 2, 300, 64}), k = at::randn({1, 2, 300, 64}),
                   v = at::randn({1, 2, 300, 64});
  const at::Tensor out = attention(q.to(at::kBFloat16), k.to(at::kBFloat16), v.to(at::kBFloat16));
  EXPECT_EQ(out.scalar_type(), at::kBFloat16);
  EXPECT_LT((out.to(at::kFloat) - naiveAttention(q, k, v)).abs().max().item<double>(), 5e-2);
}

TEST(Attention, AnyTileHeightGivesTheSameResult) {
  at::manual_seed(9);
  const at::Tensor q = at::randn({1, 2, 300, 32}), k = at::randn({1, 2, 700, 32}),
                   v = at::randn({1, 2, 700, 32});
  const at::Tensor ref = naiveAttention(q, k, v);
  for (const int64_t rows : {1, 7, 62, 300, 1000}) {
    EXPECT_LT((attentionWithTileRows(q, k, v, rows) - ref).abs().max().item<double>(), 1e-5)
        << rows << " rows";
  }
  EXPECT_THROW(attentionWithTileRows(q, k, v, 0), Error);
}

TEST(Attention, TileRowsBoundTheScoreMemoryInEqualTiles) {
  EXPECT_EQ(attentionTileRows(1, 1), 1);
  EXPECT_EQ(attentionTileRows(5000, 1), 500);        // at most 512 rows: 10 tiles of 500
  EXPECT_EQ(attentionTileRows(1041, 1041), 347);     // 2 MiB: 503 rows at most, 3 equal tiles
  EXPECT_EQ(attentionTileRows(2082, 2082), 232);     // 251 at most, 9 tiles
  EXPECT_EQ(attentionTileRows(100000, 100000), 32);  // at least 32 rows
  EXPECT_EQ(attentionTileRows(20, 100000), 20);
}

}  // namespace
}  // namespace carve::engine
