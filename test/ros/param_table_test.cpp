#include "carve_ros/ros/param_table.h"

#include <gtest/gtest.h>

#include <limits>

#include "carve_ros/ros/carve_params.h"
#include "carve_ros/ros/octomap_params.h"

namespace carve_ros {
namespace {

TEST(ParamTableTest, AValueOfTheWrongTypeIsAnErrorNamingTheKey) {
  XmlRpc::XmlRpcValue half(4.5);
  int queue_size = 4;
  EXPECT_EQ(fromParamValue("queue_size", half, queue_size),
            "~queue_size is 4.5 (a double); expected an integer");
  EXPECT_EQ(queue_size, 4) << "unchanged on error";

  XmlRpc::XmlRpcValue text("yes");
  bool flag = false;
  EXPECT_EQ(fromParamValue("publish_tf", text, flag),
            "~publish_tf is yes (a string); expected a bool (true/false)");
  XmlRpc::XmlRpcValue number(3);
  std::string frame = "map";
  EXPECT_EQ(fromParamValue("map_frame", number, frame),
            "~map_frame is 3 (an integer); expected a string");
  EXPECT_EQ(frame, "map");
}

TEST(ParamTableTest, MatchingTypesAreReadAndAnIntServesAsANumber) {
  XmlRpc::XmlRpcValue seven(7);
  int i = 0;
  EXPECT_EQ(fromParamValue("n", seven, i), "");
  EXPECT_EQ(i, 7);
  double d = 0.0;
  EXPECT_EQ(fromParamValue("x", seven, d), "");
  EXPECT_EQ(d, 7.0);
  float f = 0.0f;
  XmlRpc::XmlRpcValue quarter(0.25);
  EXPECT_EQ(fromParamValue("f", quarter, f), "");
  EXPECT_EQ(f, 0.25f);
  XmlRpc::XmlRpcValue yes(true);
  bool b = false;
  EXPECT_EQ(fromParamValue("b", yes, b), "");
  EXPECT_TRUE(b);
}

TEST(ParamTableTest, TimingParametersAreRangeChecked) {
  CarveNodeletConfig config;
  config.engine.kind = "groundtruth";
  ASSERT_EQ(validate(config), "");
  config.image_timeout_s = 0.0;  // would make the worker spin and flush after every frame
  EXPECT_NE(validate(config).find("~image_timeout_s must be in (0, 3600]"), std::string::npos);
  config.image_timeout_s = 5.0;
  config.tf_timeout_s = -1.0;
  EXPECT_NE(validate(config).find("~tf_timeout_s"), std::string::npos);
  config.tf_timeout_s = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(validate(config).find("~tf_timeout_s"), std::string::npos);
  config.tf_timeout_s = 0.5;
  config.depth_sync_tolerance_s = 0.0;
  EXPECT_NE(validate(config).find("~depth_sync_tolerance_s"), std::string::npos);
  config.depth_sync_tolerance_s = 0.02;
  config.time_jump_back_s = 0.0;
  EXPECT_NE(validate(config).find("~time_jump_back_s"), std::string::npos);
  config.time_jump_back_s = 1.0;
  config.queue_size = 0;
  EXPECT_NE(validate(config).find("~queue_size"), std::string::npos);

  OctomapNodeletConfig octomap;
  ASSERT_EQ(validate(octomap), "");
  octomap.publish_period_s = 0.0;
  EXPECT_NE(validate(octomap).find("~publish_period_s"), std::string::npos);
  octomap.publish_period_s = 1.0;
  octomap.prune_period_s = -1.0;
  EXPECT_NE(validate(octomap).find("~prune_period_s"), std::string::npos);
  octomap.prune_period_s = 0.0;  // never: allowed
  EXPECT_EQ(validate(octomap), "");
}

}  // namespace
}  // namespace carve_ros
