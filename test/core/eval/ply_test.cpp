#include "carve_ros/core/eval/ply.h"

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "eval_fixtures.h"

namespace carve::eval {
namespace {

using test::cloudOf;

std::filesystem::path tempFile(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("carve_ply_" + name);
}

TEST(Ply, RoundTripsAsciiAndBinaryWithColour) {
  PointCloud cloud = cloudOf({{0.1f, -2.5f, 3.25f}, {1e-3f, 4.0f, -0.75f}});
  cloud.colors = {{255, 0, 10}, {1, 2, 3}};
  for (const auto format : {PlyFormat::kAscii, PlyFormat::kBinaryLittleEndian}) {
    const auto file = tempFile("rt.ply");
    writePly(file, cloud, format);
    const auto back = readPly(file);
    ASSERT_EQ(back.points.size(), 2u);
    ASSERT_TRUE(back.hasColors());
    for (int i = 0; i < 2; ++i) {
      EXPECT_EQ(back.points[i], cloud.points[i]);
      EXPECT_EQ(back.colors[i], cloud.colors[i]);
    }
    std::filesystem::remove(file);
  }
}

TEST(Ply, ReadsDoublesExtraPropertiesAndFaces) {
  const auto file = tempFile("extra.ply");
  {
    std::ofstream out(file, std::ios::binary);
    out << "ply\nformat binary_little_endian 1.0\ncomment x\nelement vertex 1\n"
           "property double x\nproperty double y\nproperty double z\nproperty float nx\n"
           "property uchar red\nproperty uchar green\nproperty uchar blue\n"
           "element face 0\nproperty list uchar int vertex_indices\nend_header\n";
    const double xyz[3] = {1.5, -2.0, 0.25};
    out.write(reinterpret_cast<const char*>(xyz), sizeof(xyz));
    const float nx = 0.0f;
    out.write(reinterpret_cast<const char*>(&nx), 4);
    out.write("\x07\x08\x09", 3);
  }
  const auto cloud = readPly(file);
  ASSERT_EQ(cloud.points.size(), 1u);
  EXPECT_EQ(cloud.points[0], Eigen::Vector3f(1.5f, -2.0f, 0.25f));
  EXPECT_EQ(cloud.colors[0][2], 9);
  std::filesystem::remove(file);
}

TEST(Ply, MalformedFilesThrowNamingTheFile) {
  const auto file = tempFile("bad.ply");
  auto expectError = [&](const std::string& content, const std::string& fragment) {
    std::ofstream(file, std::ios::binary) << content;
    try {
      readPly(file);
      ADD_FAILURE() << "expected carve::Error for: " << fragment;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expectError("off\n", "not a PLY");
  expectError(
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n1 2 3\n",
      "truncated");
  expectError(
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n123456789012",
      "truncated");
  expectError("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
              "lacks x, y or z");
  expectError(
      "ply\nformat binary_big_endian 1.0\nelement vertex 0\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n",
      "unsupported");
  expectError("ply\nformat ascii 1.0\nelement vertex 1\n", "end_header");
  EXPECT_THROW(readPly(tempFile("missing.ply")), Error);
  std::filesystem::remove(file);
}

// Colours are written only when there is one per point; a mismatched cloud keeps its points.
TEST(Ply, WritesNoColoursUnlessOnePerPoint) {
  PointCloud cloud = cloudOf({{1.0f, 2.0f, 3.0f}, {4.0f, 5.0f, 6.0f}});
  cloud.colors = {{9, 8, 7}};
  const auto file = tempFile("mismatched.ply");
  writePly(file, cloud, PlyFormat::kAscii);
  const auto back = readPly(file);
  ASSERT_EQ(back.points.size(), 2u);
  EXPECT_EQ(back.points[1], cloud.points[1]);
  EXPECT_FALSE(back.hasColors());
  std::filesystem::remove(file);
}

}  // namespace
}  // namespace carve::eval
