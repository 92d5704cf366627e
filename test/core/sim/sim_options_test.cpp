#include "carve_ros/core/sim/sim_options.h"

#include <cmath>
#include <string>
#include <vector>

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

TEST(SimOptions, DistortionModelsTakeTheirDefaultsAndOwnCoefficients) {
  using Model = geometry::LensDistortion::Model;
  EXPECT_EQ(SimOptions().distortion, Model::kNone);
  EXPECT_TRUE(SimOptions().lensDistortion().isIdentity());
  const SimOptions webcam = parseSimOptions("distortion=plumb_bob");
  EXPECT_EQ(webcam.lensDistortion().model, Model::kPlumbBob);
  EXPECT_EQ(webcam.lensDistortion().coefficients, (std::vector<double>{-0.25, 0.08, 0, 0, 0}));
  const SimOptions mine = parseSimOptions("k2=0.01,distortion=plumb_bob,p1=0.001,k3=-0.002");
  EXPECT_EQ(mine.lensDistortion().coefficients,
            (std::vector<double>{-0.25, 0.01, 0.001, 0, -0.002}));
  const SimOptions fisheye = parseSimOptions("distortion=equidistant,k1=0.05,k4=-0.001");
  EXPECT_EQ(fisheye.lensDistortion().model, Model::kEquidistant);
  EXPECT_EQ(fisheye.lensDistortion().coefficients, (std::vector<double>{0.05, 0, 0, -0.001}));
}

TEST(SimOptions, LensAndTiltRoundTrip) {
  for (const char* text :
       {"distortion=plumb_bob,k1=-0.1234567,p2=0.0003,tilt_deg=15",
        "distortion=equidistant,k2=0.01,k4=0.002,roll_deg=-7.5", "tilt_deg=-12.25,roll_deg=3"}) {
    const SimOptions o = parseSimOptions(text);
    const SimOptions back = parseSimOptions(o.toString());
    EXPECT_EQ(back.toString(), o.toString()) << text;
    EXPECT_EQ(back.lensDistortion().coefficients, o.lensDistortion().coefficients) << text;
    EXPECT_EQ(back.tilt_deg, o.tilt_deg);
    EXPECT_EQ(back.roll_deg, o.roll_deg);
  }
  EXPECT_DOUBLE_EQ(parseSimOptions("tilt_deg=15,roll_deg=-4").tilt_deg, 15.0);
  EXPECT_DOUBLE_EQ(parseSimOptions("tilt_deg=15,roll_deg=-4").roll_deg, -4.0);
}

TEST(SimOptions, LensErrorsNameTheKeyAndTheValidChoices) {
  std::string message = parseError("distortion=fisheye");
  EXPECT_NE(message.find("none, plumb_bob, equidistant"), std::string::npos) << message;
  message = parseError("k1=-0.2");  // no model
  EXPECT_NE(message.find("'k1'"), std::string::npos) << message;
  message = parseError("distortion=plumb_bob,k4=0.1");
  EXPECT_NE(message.find("'k4'"), std::string::npos) << message;
  message = parseError("distortion=equidistant,p1=0.01");
  EXPECT_NE(message.find("'p1'"), std::string::npos) << message;
  message = parseError("distortion=plumb_bob,k1=-0.9");  // folds over inside the image
  EXPECT_NE(message.find("folds over"), std::string::npos) << message;
  EXPECT_NE(parseError("tilt_deg=75").find("'tilt_deg'"), std::string::npos);
  EXPECT_NE(parseError("roll_deg=abc").find("'roll_deg'"), std::string::npos);
  EXPECT_NE(parseError("colour=1").find("tilt_deg"), std::string::npos);
}

}  // namespace
}  // namespace carve::sim
