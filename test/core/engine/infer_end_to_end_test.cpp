// Runs the built carve_infer binary on the parity fixture, as a user would, and compares every
// output tensor with the reference's expected.safetensors.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>

#include "carve_ros/core/engine/safetensors.h"
#include "test_support.h"

#ifndef CARVE_INFER_BINARY
#define CARVE_INFER_BINARY ""  // module.cmake sets it when the carve_infer tool is built
#endif

namespace carve::engine {
namespace {

namespace fs = std::filesystem;

#define CARVE_REQUIRE_INFER_BINARY()                                                \
  if (std::string(CARVE_INFER_BINARY).empty()) {                                    \
    GTEST_SKIP() << "SKIPPED: carve_infer is not built (CARVE_INFER_BINARY unset)"; \
  }

int runInfer(const std::string& arguments, const fs::path& log) {
  const std::string command =
      std::string("'") + CARVE_INFER_BINARY + "' " + arguments + " > '" + log.string() + "' 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string readLog(const fs::path& log) {
  std::ifstream in(log);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Every tensor of expected.safetensors (but the aggregator layers, which the CLI does not
// write) within 1e-3 * max|expected| + 1e-5; `images` against inputs.safetensors within 1/255.
void compareWithFixture(const fs::path& dir, const fs::path& out_path, const std::string& label) {
  const auto expected = SafetensorsFile::open((dir / "expected.safetensors").string());
  const auto inputs = SafetensorsFile::open((dir / "inputs.safetensors").string());
  const auto got = SafetensorsFile::open(out_path.string());
  const auto compare = [&](const TensorView& want, const std::string& name, double tolerance) {
    ASSERT_TRUE(got.contains(name)) << label << ": output lacks " << name;
    const TensorView& have = got.tensor(name);
    ASSERT_EQ(have.dtype, DType::kF32) << name;
    ASSERT_EQ(have.shape, want.shape) << label << ": " << name;
    const auto* a = static_cast<const float*>(have.data);
    const auto* b = static_cast<const float*>(want.data);
    double max_abs = 0.0;
    double max_error = 0.0;
    for (std::int64_t i = 0; i < want.numel(); ++i) {
      max_abs = std::max(max_abs, std::abs(static_cast<double>(b[i])));
      const double error = std::abs(static_cast<double>(a[i]) - b[i]);
      max_error = std::isnan(error) ? INFINITY : std::max(max_error, error);
    }
    const double bound = tolerance < 0 ? 1e-3 * max_abs + 1e-5 : tolerance;
    std::cout << label << " " << name << ": max |error| = " << max_error << " (bound " << bound
              << ", max |expected| " << max_abs << ")\n";
    EXPECT_LE(max_error, bound) << label << ": " << name;
  };
  for (const char* name : {"pose_enc", "depth", "depth_conf", "world_points", "world_points_conf",
                           "extrinsic", "intrinsic", "unprojected_points"}) {
    compare(expected.tensor(name), name, -1.0);
  }
  compare(inputs.tensor("images"), "images", 1.0 / 255.0 + 1e-7);
}

TEST(InferEndToEnd, FromPngs) {
  CARVE_REQUIRE_INFER_BINARY();
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  const fs::path out = fs::temp_directory_path() / "carve_infer_e2e_png.safetensors";
  const fs::path log = fs::temp_directory_path() / "carve_infer_e2e_png.log";
  const std::string images = "'" + (dir / "images" / "000.png").string() + "' '" +
                             (dir / "images" / "001.png").string() + "' '" +
                             (dir / "images" / "002.png").string() + "'";
  const int rc = runInfer("--weights '" + (dir / "weights.safetensors").string() + "' --config '" +
                              (dir / "config.json").string() + "' --images " + images +
                              " --threads 1 --out '" + out.string() + "'",
                          log);
  ASSERT_EQ(rc, 0) << readLog(log);
  compareWithFixture(dir, out, "png");
}

TEST(InferEndToEnd, FromInputsTensorAndImageDir) {
  CARVE_REQUIRE_INFER_BINARY();
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  const fs::path out = fs::temp_directory_path() / "carve_infer_e2e_inputs.safetensors";
  const fs::path log = fs::temp_directory_path() / "carve_infer_e2e_inputs.log";
  const int rc =
      runInfer("--weights '" + (dir / "weights.safetensors").string() + "' --config '" +
                   (dir / "config.json").string() + "' --image-dir '" + (dir / "images").string() +
                   "' --inputs '" + (dir / "inputs.safetensors").string() +
                   "' --threads 1 --out '" + out.string() + "'",
               log);
  ASSERT_EQ(rc, 0) << readLog(log);
  compareWithFixture(dir, out, "inputs");
}

TEST(InferEndToEnd, ExitCodes) {
  CARVE_REQUIRE_INFER_BINARY();
  const fs::path log = fs::temp_directory_path() / "carve_infer_e2e_codes.log";
  EXPECT_EQ(runInfer("--help", log), 0);
  EXPECT_NE(readLog(log).find("--weights"), std::string::npos);
  EXPECT_EQ(runInfer("--bogus", log), 2);
  EXPECT_NE(readLog(log).find("unknown argument '--bogus'"), std::string::npos) << readLog(log);
  EXPECT_EQ(runInfer("--weights w.safetensors --images a.png", log), 2);  // no --out
  EXPECT_EQ(runInfer("--weights w --images a.png --out o --dtype fp64", log), 2);
  EXPECT_EQ(runInfer("--weights /nonexistent.safetensors --inputs /nonexistent_in.safetensors "
                     "--out /tmp/carve_never.safetensors",
                     log),
            1);
  EXPECT_NE(readLog(log).find("/nonexistent_in.safetensors"), std::string::npos) << readLog(log);
}

TEST(InferEndToEnd, Fp16OnCpuIsAClearError) {
  CARVE_REQUIRE_INFER_BINARY();
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  const fs::path log = fs::temp_directory_path() / "carve_infer_e2e_fp16.log";
  const int rc = runInfer("--weights '" + (dir / "weights.safetensors").string() + "' --config '" +
                              (dir / "config.json").string() + "' --inputs '" +
                              (dir / "inputs.safetensors").string() +
                              "' --dtype fp16 --out /tmp/carve_never.safetensors",
                          log);
  EXPECT_EQ(rc, 1);
  EXPECT_NE(readLog(log).find("fp16 needs CUDA"), std::string::npos) << readLog(log);
}

}  // namespace
}  // namespace carve::engine
