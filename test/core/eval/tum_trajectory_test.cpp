#include "carve_ros/core/eval/tum_trajectory.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "eval_fixtures.h"

namespace carve::eval {
namespace {

using test::pose;

std::filesystem::path tempFile(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("carve_eval_" + name);
}

TEST(Associate, NearestWithinToleranceOneToOne) {
  const Trajectory a = {pose(1.000, 0, 0, 0), pose(1.100, 0, 0, 0), pose(1.200, 0, 0, 0)};
  const Trajectory b = {pose(1.005, 0, 0, 0), pose(1.130, 0, 0, 0), pose(1.190, 0, 0, 0),
                        pose(1.210, 0, 0, 0)};
  const auto pairs = associate(a, b, 0.02);
  // 1.000-1.005 (5 ms); 1.100 has nothing within 20 ms (1.130 is 30 ms away); 1.200 ties
  // 1.190/1.210 and takes the earlier.
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0], std::make_pair(std::size_t{0}, std::size_t{0}));
  EXPECT_EQ(pairs[1], std::make_pair(std::size_t{2}, std::size_t{2}));

  // Two candidates for one pose: the closer one wins and the other stays unmatched.
  const Trajectory c = {pose(1.000, 0, 0, 0), pose(1.010, 0, 0, 0)};
  const Trajectory d = {pose(1.006, 0, 0, 0)};
  const auto greedy = associate(c, d, 0.02);
  ASSERT_EQ(greedy.size(), 1u);
  EXPECT_EQ(greedy[0].first, 1u);  // 4 ms beats 6 ms
  EXPECT_TRUE(associate(c, Trajectory{}, 0.02).empty());
}

TEST(TumTrajectory, RoundTripsAndSkipsComments) {
  const auto file = tempFile("roundtrip.tum");
  const Trajectory in = {pose(1305031102.175304, 1, 2, 3, 30), pose(1305031102.211214, -1, 0.5, 2)};
  writeTumTrajectory(file, in);
  const Trajectory out = readTumTrajectory(file);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_NEAR(out[0].stamp_s, in[0].stamp_s, 1e-6);
  EXPECT_TRUE(out[0].T_W_C.isApprox(in[0].T_W_C, 1e-8));
  EXPECT_TRUE(out[1].T_W_C.isApprox(in[1].T_W_C, 1e-8));
  std::filesystem::remove(file);
}

// report.json quotes trajectory.tum's stamps (formatTumStamp), so these bytes must not change.
TEST(TumTrajectory, WritesTheExactFormatReportsQuote) {
  const auto file = tempFile("format.tum");
  writeTumTrajectory(file, {pose(1305031102.175304, 1, 2, 3, 30), pose(0.5, 0, -0.25, 0)});
  std::ifstream in(file);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text,
            "# timestamp tx ty tz qx qy qz qw\n"
            "1305031102.175304 1.000000000 2.000000000 3.000000000 0.000000000 0.000000000 "
            "0.258819045 0.965925826\n"
            "0.500000 0.000000000 -0.250000000 0.000000000 0.000000000 0.000000000 0.000000000 "
            "1.000000000\n");
  EXPECT_EQ(formatTumStamp(1305031102.175304), "1305031102.175304");
  std::filesystem::remove(file);
}

TEST(TumTrajectory, MalformedLinesThrowNamingFileAndLine) {
  const auto file = tempFile("bad.tum");
  std::ofstream(file) << "# header\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n";
  try {
    readTumTrajectory(file);
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line 3"), std::string::npos) << e.what();
  }
  std::ofstream(file) << "1.0 0 0 zero 0 0 0 1\n";
  EXPECT_THROW(readTumTrajectory(file), Error);
  std::ofstream(file) << "1.0 0 0 0 0 0 0 0\n";  // zero quaternion
  EXPECT_THROW(readTumTrajectory(file), Error);
  EXPECT_THROW(readTumTrajectory(tempFile("missing.tum")), Error);
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace carve::eval
