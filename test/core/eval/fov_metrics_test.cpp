#include "carve_ros/core/eval/fov_metrics.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

namespace carve::eval {
namespace {

std::filesystem::path writeJson(const std::string& name, const std::string& text) {
  const auto file = std::filesystem::temp_directory_path() / ("carve_fov_" + name);
  std::ofstream(file) << text;
  return file;
}

TEST(FovMetrics, HandComputedRelativeError) {
  // Frame a: x 1.0 -> 1.1 (0.1), y 0.8 -> 0.76 (0.05): 0.075. Frame b: x 1.0 -> 0.98 (0.02),
  // y exact: 0.01. Mean 0.0425; per axis x (0.1 + 0.02) / 2 = 0.06, y 0.025.
  const std::vector<FrameFov> gt = {{"a", -1, 1.0, 0.8}, {"b", -1, 1.0, 0.8}};
  const std::vector<FrameFov> pred = {{"b", -1, 0.98, 0.8}, {"a", -1, 1.1, 0.76}};
  const auto r = evaluateFov(gt, pred);
  EXPECT_EQ(r.frames, 2u);
  EXPECT_NEAR(r.fov_rel, 0.0425, 1e-12);
  EXPECT_NEAR(r.fov_rel_x, 0.06, 1e-12);
  EXPECT_NEAR(r.fov_rel_y, 0.025, 1e-12);
}

TEST(FovMetrics, ReadsIntrinsicsFovAndOneCameraFiles) {
  // 7-Scenes: fx = 585 at 640 px -> fov_x = 2 atan(320 / 585).
  const auto gt = writeJson("gt.json", R"({"fx": 585, "fy": 585, "width": 640, "height": 480})");
  const auto pred = writeJson("pred.json", R"({"frames": [
      {"name": "000000", "index": 0, "K": [[600, 0, 320], [0, 600, 240], [0, 0, 1]],
       "width": 640, "height": 480},
      {"name": "000001", "index": 1, "fov_x_deg": 57.0, "fov_y_deg": 44.0}]})");
  const auto g = readFovJson(gt);
  ASSERT_EQ(g.size(), 1u);
  EXPECT_NEAR(g[0].fov_x_rad, 2.0 * std::atan(320.0 / 585.0), 1e-12);
  const auto p = readFovJson(pred);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_NEAR(p[0].fov_y_rad, 2.0 * std::atan(240.0 / 600.0), 1e-12);
  EXPECT_NEAR(p[1].fov_x_rad, 57.0 * M_PI / 180.0, 1e-12);
  const auto r = evaluateFov(g, p);  // one ground-truth camera applies to both frames
  EXPECT_EQ(r.frames, 2u);
  const double gx = 2.0 * std::atan(320.0 / 585.0), gy = 2.0 * std::atan(240.0 / 585.0);
  const double f0 = 0.5 * (std::abs(2.0 * std::atan(320.0 / 600.0) - gx) / gx +
                           std::abs(2.0 * std::atan(240.0 / 600.0) - gy) / gy);
  const double f1 =
      0.5 * (std::abs(57.0 * M_PI / 180.0 - gx) / gx + std::abs(44.0 * M_PI / 180.0 - gy) / gy);
  EXPECT_NEAR(r.fov_rel, 0.5 * (f0 + f1), 1e-12);
  // An object keyed by frame name.
  const auto keyed =
      readFovJson(writeJson("keyed.json", R"({"a": {"fov_x": 1.0}, "b": {"fov_y": 0.5}})"));
  ASSERT_EQ(keyed.size(), 2u);
  EXPECT_EQ(keyed[1].name, "b");
  EXPECT_TRUE(std::isnan(keyed[0].fov_y_rad));
}

TEST(FovMetrics, MalformedFilesThrow) {
  EXPECT_THROW(readFovJson(writeJson("bad1.json", "{not json")), Error);
  EXPECT_THROW(readFovJson(writeJson("bad2.json", R"([{"name": "a"}])")), Error);
  EXPECT_THROW(readFovJson(writeJson("bad3.json", R"([{"fx": "big", "width": 1, "height": 1}])")),
               Error);
  EXPECT_THROW(readFovJson(writeJson("bad4.json", "[]")), Error);
  EXPECT_THROW(readFovJson("/nonexistent/fov.json"), Error);
  const std::vector<FrameFov> two = {{"", -1, 1, 1}, {"", -1, 1, 1}};
  const std::vector<FrameFov> three = {{"", -1, 1, 1}, {"", -1, 1, 1}, {"", -1, 1, 1}};
  EXPECT_THROW(evaluateFov(two, three), Error);
  EXPECT_THROW(evaluateFov({{"a", -1, 1, 1}, {"b", -1, 1, 1}}, {{"c", -1, 1, 1}}), Error);
}

}  // namespace
}  // namespace carve::eval
