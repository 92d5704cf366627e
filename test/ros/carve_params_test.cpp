#include "carve_ros/ros/carve_params.h"
#include "carve_ros/ros/octomap_params.h"

#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>

namespace carve_ros {
namespace {

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

TEST(CarveParamsTest, DefaultsAreValidExceptForMissingWeights) {
  CarveNodeletConfig config;
  EXPECT_NE(validate(config).find("~weights"), std::string::npos);
  config.engine.weights = "/some/model.safetensors";
  EXPECT_EQ(validate(config), "");
  config.engine.kind = "groundtruth";
  config.engine.weights.clear();
  EXPECT_EQ(validate(config), "");
}

TEST(CarveParamsTest, BadValuesNameTheParameterAndTheValidChoices) {
  CarveNodeletConfig config;
  config.engine.kind = "groundtruth";
  config.engine.device = "tpu";
  EXPECT_NE(validate(config).find("~device is 'tpu'; valid: cpu, cuda"), std::string::npos);
  config.engine.device = "cpu";
  config.odom_frame = "odom";
  EXPECT_NE(validate(config).find("~odom_frame and ~base_frame"), std::string::npos);
  config.base_frame = "base_link";
  EXPECT_EQ(validate(config), "");
  config.map_frame = "/map";
  EXPECT_NE(validate(config).find("not start with '/'"), std::string::npos);
}

TEST(CarveParamsTest, MapAlignmentIsCheckedAndAutoFollowsOdometry) {
  CarveNodeletConfig config;
  config.engine.kind = "groundtruth";
  EXPECT_EQ(resolvedMapAlignment(config), carve::stream::MapAlignment::kGravity);
  config.map_alignment = "level";
  EXPECT_NE(validate(config).find("~map_alignment is 'level'; valid: auto, gravity, odom, camera"),
            std::string::npos);
  config.map_alignment = "odom";
  EXPECT_NE(validate(config).find("~map_alignment odom needs ~odom_frame"), std::string::npos);
  config.odom_frame = "odom";
  config.base_frame = "base_link";
  EXPECT_EQ(validate(config), "");
  config.map_alignment = "auto";
  EXPECT_EQ(resolvedMapAlignment(config), carve::stream::MapAlignment::kOdom);
  config.map_alignment = "camera";
  EXPECT_EQ(resolvedMapAlignment(config), carve::stream::MapAlignment::kCamera);
}

TEST(CarveParamsTest, CameraInputsAreChecked) {
  CarveNodeletConfig config;
  config.engine.kind = "groundtruth";
  EXPECT_EQ(config.transport, ImageTransportKind::kRaw);
  EXPECT_EQ(config.pipeline.intrinsics.mode, carve::stream::IntrinsicsMode::kEstimated);
  config.use_imu = true;
  EXPECT_EQ(validate(config), "");  // auto without odometry = gravity
  config.map_alignment = "camera";
  EXPECT_NE(validate(config).find("~use_imu levels the map by gravity: it needs ~map_alignment "
                                  "gravity (or auto without ~odom_frame), got 'camera'"),
            std::string::npos);
  config.map_alignment = "gravity";
  config.camera_info_sync_tolerance_s = 0.0;
  EXPECT_NE(validate(config).find("~camera_info_sync_tolerance_s must be in (0, 1] s"),
            std::string::npos);
  config.camera_info_sync_tolerance_s = 0.02;
  config.pipeline.intrinsics.mode = carve::stream::IntrinsicsMode::kCalibrated;
  EXPECT_EQ(validate(config), "");
  std::vector<std::string> transports;
  for (const auto& [name, kind] : imageTransportNames()) transports.push_back(name);
  EXPECT_EQ(transports, (std::vector<std::string>{"raw", "compressed"}));
  EXPECT_EQ(depthTransportNames().back().first, "compressedDepth");
}

TEST(CarveParamsTest, NamesAreUnique) {
  std::set<std::string> names;
  for (const auto& entry : carveNodeletParams()) {
    EXPECT_TRUE(names.insert(entry.name).second) << "duplicate parameter " << entry.name;
  }
}

// Every parameter is in the shipped yaml and documented in the README, and the yaml has no key
// the nodelet does not read.
template <typename Config>
void expectYamlAndReadmeCover(const std::vector<ParamEntry<Config>>& params,
                              const std::string& yaml_file) {
  const std::string yaml = readFile(std::string(CARVE_SOURCE_DIR) + "/" + yaml_file);
  const std::string readme = readFile(std::string(CARVE_SOURCE_DIR) + "/README.md");
  ASSERT_FALSE(yaml.empty()) << yaml_file;
  ASSERT_FALSE(readme.empty());
  std::set<std::string> table;
  for (const auto& entry : params) {
    table.insert(entry.name);
    EXPECT_NE(yaml.find("\n" + entry.name + ":"), std::string::npos)
        << entry.name << " missing from " << yaml_file;
    EXPECT_NE(readme.find("`~" + entry.name + "`"), std::string::npos)
        << entry.name << " missing from README.md";
  }
  std::istringstream lines(yaml);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#' || line[0] == ' ') continue;
    const std::string key = line.substr(0, line.find(':'));
    EXPECT_TRUE(table.count(key)) << yaml_file << " sets unknown key " << key;
  }
}

TEST(CarveParamsTest, ShippedYamlAndReadmeCoverTheTable) {
  expectYamlAndReadmeCover(carveNodeletParams(), "config/carve.yaml");
}

TEST(CarveParamsTest, MarkdownTableListsEveryParameterWithItsDefault) {
  const std::string table = markdownTable(carveNodeletParams());
  EXPECT_NE(table.find("| `~queue_size` | `4` |"), std::string::npos) << table;
  EXPECT_NE(table.find("| `~map_frame` | `\"map\"` |"), std::string::npos) << table;
  EXPECT_NE(
      table.find("| `~window_size` | `8` | frames per network window (GPU 16, CPU 8), or auto"),
      std::string::npos)
      << table;
}

TEST(CarveParamsTest, WindowSizeIsANumberOrAuto) {
  CarveNodeletConfig config;
  XmlRpc::XmlRpcValue twelve(12);
  EXPECT_EQ(readWindowSize(twelve, config), "");
  EXPECT_EQ(config.pipeline.windows.window_size, 12);
  EXPECT_FALSE(config.window_size_auto);
  XmlRpc::XmlRpcValue automatic("auto");
  EXPECT_EQ(readWindowSize(automatic, config), "");
  EXPECT_TRUE(config.window_size_auto);
  EXPECT_EQ(carveNodeletParams()[0].name, "map_frame");
  for (const auto& entry : carveNodeletParams()) {
    if (entry.name == "window_size") {
      EXPECT_EQ(entry.show(config), "auto");
    }
  }
  // A bad value names the parameter and what it accepts; the config is unchanged.
  XmlRpc::XmlRpcValue big("big");
  EXPECT_EQ(readWindowSize(big, config),
            "~window_size is big (a string); expected an integer or auto");
  XmlRpc::XmlRpcValue half(8.5);
  EXPECT_EQ(readWindowSize(half, config),
            "~window_size is 8.5 (a double); expected an integer or auto");
  EXPECT_TRUE(config.window_size_auto);
  EXPECT_EQ(config.pipeline.windows.window_size, 12);
}

TEST(CarveParamsTest, WindowSizeAutoIsResolvedFromTheFreeMemory) {
  constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;
  CarveNodeletConfig config;
  config.engine.weights = "/some/model.safetensors";
  std::string reason;
  // Not auto: untouched.
  EXPECT_EQ(resolveAutoWindowSize(config, 1.0 * kGiB, &reason), "");
  EXPECT_EQ(config.pipeline.windows.window_size, 8);
  config.window_size_auto = true;
  EXPECT_EQ(resolveAutoWindowSize(config, 12.0 * kGiB, &reason), "");
  const int small = config.pipeline.windows.window_size;
  EXPECT_GE(small, config.pipeline.windows.overlap + 2);
  EXPECT_NE(reason.find("window_size auto = " + std::to_string(small) + " on cpu (fp32"),
            std::string::npos)
      << reason;
  EXPECT_EQ(validate(config), "");
  EXPECT_EQ(resolveAutoWindowSize(config, 64.0 * kGiB, &reason), "");
  EXPECT_GT(config.pipeline.windows.window_size, small);
  // Not even the smallest window fits: an error naming the parameter, nothing chosen.
  config.pipeline.windows.window_size = 8;
  const std::string error = resolveAutoWindowSize(config, 2.0 * kGiB, &reason);
  EXPECT_EQ(error.rfind("~window_size auto: not even the smallest window of 4 frames", 0), 0u)
      << error;
  EXPECT_EQ(config.pipeline.windows.window_size, 8);
  // The groundtruth engine runs no network: the default stays.
  config.engine.kind = "groundtruth";
  config.engine.weights.clear();
  EXPECT_EQ(resolveAutoWindowSize(config, 1.0 * kGiB, &reason), "");
  EXPECT_EQ(config.pipeline.windows.window_size, 8);
  EXPECT_NE(reason.find("groundtruth engine runs no network"), std::string::npos) << reason;
}

}  // namespace
}  // namespace carve_ros

namespace carve_ros {
namespace {

TEST(OctomapParamsTest, ShippedYamlAndReadmeCoverTheTable) {
  expectYamlAndReadmeCover(octomapNodeletParams(), "config/octomap.yaml");
}

TEST(OctomapParamsTest, DefaultsFollowOctomapServer) {
  const OctomapNodeletConfig config;
  EXPECT_EQ(config.mapper.integrator.prob_hit, 0.7);
  EXPECT_EQ(config.mapper.integrator.prob_miss, 0.4);
  EXPECT_EQ(config.mapper.integrator.clamping_min, 0.12);
  EXPECT_EQ(config.mapper.integrator.clamping_max, 0.97);
  EXPECT_EQ(validate(config), "");
  OctomapNodeletConfig bad;
  bad.frame_id = "/map";
  EXPECT_NE(validate(bad).find("~frame_id"), std::string::npos);
  OctomapNodeletConfig band;
  band.projection.min_height_m = 2.0;
  EXPECT_NE(
      validate(band).find("~projected_map/min_height must be below ~projected_map/max_height"),
      std::string::npos);
}

}  // namespace
}  // namespace carve_ros
