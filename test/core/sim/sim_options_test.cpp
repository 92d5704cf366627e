#include "carve_ros/core/sim/sim_options.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

namespace carve::sim {
namespace {

// The message of the carve::Error that parsing `text` throws (fails the test if none).
std::string parseError(const std::string& text) {
  try {
    parseSimOptions(text);
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no carve::Error for '" << text << "'";
  return "";
}

TEST(SimOptions, EmptyMeansDefaults) {
  const SimOptions parsed = parseSimOptions("");
  EXPECT_EQ(parsed.toString(), SimOptions().toString());
  EXPECT_EQ(parsed.frames, 60);
  EXPECT_EQ(parsed.width, 640);
  EXPECT_EQ(parsed.height, 480);
  EXPECT_EQ(parsed.path, PathKind::kOrbit);
  EXPECT_TRUE(SimOptions().validate().empty());
}

TEST(SimOptions, ParsesEveryKey) {
  const SimOptions o = parseSimOptions(
      " frames=12, width=320,height=200,fov_deg=75.5,fx=0,fps=15,speed=0.25,path=lemniscate,"
      "seed=42,supersample=2,threads=3,");
  EXPECT_EQ(o.frames, 12);
  EXPECT_EQ(o.width, 320);
  EXPECT_EQ(o.height, 200);
  EXPECT_DOUBLE_EQ(o.fov_deg, 75.5);
  EXPECT_DOUBLE_EQ(o.fps, 15.0);
  EXPECT_DOUBLE_EQ(o.speed, 0.25);
  EXPECT_EQ(o.path, PathKind::kLemniscate);
  EXPECT_EQ(o.seed, 42u);
  EXPECT_EQ(o.supersample, 2);
  EXPECT_EQ(o.threads, 3);
  EXPECT_EQ(parseSimOptions(o.toString()).toString(), o.toString());
}

TEST(SimOptions, CameraFromFovOrFx) {
  const auto fov = parseSimOptions("width=640,height=480,fov_deg=90").camera();
  EXPECT_NEAR(fov.fx, 320.0, 1e-9);
  EXPECT_DOUBLE_EQ(fov.fx, fov.fy);
  EXPECT_DOUBLE_EQ(fov.cx, 319.5);
  EXPECT_DOUBLE_EQ(fov.cy, 239.5);
  EXPECT_NEAR(fov.fovX(), M_PI / 2, 1e-12);
  const auto fx = parseSimOptions("width=64,height=48,fx=50").camera();
  EXPECT_DOUBLE_EQ(fx.fx, 50.0);
  EXPECT_EQ(fx.width, 64);
  EXPECT_EQ(fx.height, 48);
}

TEST(SimOptions, UnknownKeyListsValidKeys) {
  const std::string message = parseError("frames=3,colour=red");
  EXPECT_NE(message.find("'colour'"), std::string::npos) << message;
  for (const char* key : {"frames", "width", "height", "fov_deg", "fx", "fps", "speed", "path",
                          "seed", "supersample", "threads"}) {
    EXPECT_NE(message.find(key), std::string::npos) << key << " missing from: " << message;
  }
}

TEST(SimOptions, BadValuesNameTheKey) {
  const struct {
    const char* text;
    const char* key;
  } cases[] = {
      {"width=abc", "'width'"},    {"width=0", "'width'"},
      {"height=-5", "'height'"},   {"frames=", "'frames'"},
      {"frames=2.5", "'frames'"},  {"fov_deg=200", "'fov_deg'"},
      {"fov_deg=x", "'fov_deg'"},  {"fx=-3", "'fx'"},
      {"fps=0", "'fps'"},          {"speed=-1", "'speed'"},
      {"speed=nan", "'speed'"},    {"supersample=5", "'supersample'"},
      {"threads=-1", "'threads'"}, {"seed=-1", "'seed'"},
      {"path=spiral", "'path'"},   {"frames=3,frames=4", "'frames'"},
      {"width", "'width'"},
  };
  for (const auto& c : cases) {
    const std::string message = parseError(c.text);
    EXPECT_NE(message.find(c.key), std::string::npos) << c.text << " -> " << message;
  }
  EXPECT_NE(parseError("path=spiral").find("orbit, lemniscate"), std::string::npos);
}

TEST(SimOptions, ValidateCatchesHandBuiltOptions) {
  SimOptions o;
  o.supersample = 0;
  EXPECT_NE(o.validate().find("supersample"), std::string::npos);
  o = SimOptions();
  o.fov_deg = 0.5;
  EXPECT_NE(o.validate().find("fov_deg"), std::string::npos);
}

}  // namespace
}  // namespace carve::sim
