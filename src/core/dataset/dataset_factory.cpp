// openDataset(spec): "kind:path,key=value,..." -> a reader, optionally sliced.
#include <cstdlib>
#include <limits>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/bag_dataset.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/dataset/image_folder_dataset.h"
#include "carve_ros/core/dataset/seven_scenes_dataset.h"
#include "carve_ros/core/dataset/tum_dataset.h"
#include "carve_ros/core/sim/sim_dataset.h"
#include "internal/dataset_options.h"
#include "internal/sliced_dataset.h"

namespace carve::dataset {
namespace {

using internal::DatasetOptions;

constexpr const char* kKinds = "images:DIR, 7scenes:DIR, tum:DIR, bag:FILE, sim[:options]";

void requirePath(const DatasetOptions& options) {
  if (options.path().empty()) {
    throw Error("dataset spec '" + options.spec() + "': kind '" + options.kind() +
                "' needs a path (" + options.kind() + ":PATH[,key=value...])");
  }
}

// fx/fy/cx/cy given together, or not at all.
std::optional<geometry::PinholeCamera> takeCamera(DatasetOptions& options) {
  const auto fx = options.takeDouble("fx");
  const auto fy = options.takeDouble("fy");
  const auto cx = options.takeDouble("cx");
  const auto cy = options.takeDouble("cy");
  const int given = !!fx + !!fy + !!cx + !!cy;
  if (given == 0) return std::nullopt;
  if (!fx || !cx || !cy) {
    throw Error("dataset spec '" + options.spec() +
                "': intrinsics need fx, cx and cy (fy defaults to fx)");
  }
  return geometry::PinholeCamera{*fx, fy.value_or(*fx), *cx, *cy, 0, 0};
}

std::unique_ptr<Dataset> openReader(DatasetOptions& options) {
  const std::string& kind = options.kind();
  if (kind == "images") {
    requirePath(options);
    ImageFolderDataset::Config config;
    config.directory = options.path();
    config.fps = options.takeDouble("fps").value_or(config.fps);
    config.camera = takeCamera(options);
    config.intrinsics_file = options.take("intrinsics").value_or("");
    options.requireAllTaken({"fps", "fx", "fy", "cx", "cy", "intrinsics", "frames", "stride"});
    return std::make_unique<ImageFolderDataset>(config);
  }
  if (kind == "7scenes") {
    requirePath(options);
    SevenScenesDataset::Config config;
    config.directory = options.path();
    config.fps = options.takeDouble("fps").value_or(config.fps);
    options.requireAllTaken({"fps", "frames", "stride"});
    return std::make_unique<SevenScenesDataset>(config);
  }
  if (kind == "tum") {
    requirePath(options);
    TumDataset::Config config;
    config.directory = options.path();
    config.max_dt_s = options.takeDouble("max_dt").value_or(config.max_dt_s);
    config.depth_units_per_m =
        options.takeDouble("depth_factor").value_or(config.depth_units_per_m);
    if (const auto preset = options.take("intrinsics")) config.camera = tumCameraPreset(*preset);
    if (const auto camera = takeCamera(options)) {
      config.camera.fx = camera->fx;
      config.camera.fy = camera->fy;
      config.camera.cx = camera->cx;
      config.camera.cy = camera->cy;
    }
    options.requireAllTaken(
        {"max_dt", "depth_factor", "intrinsics", "fx", "fy", "cx", "cy", "frames", "stride"});
    return std::make_unique<TumDataset>(config);
  }
  if (kind == "bag") {
    requirePath(options);
    BagDataset::Config config;
    config.file = options.path();
    config.image_topic = options.take("image").value_or("");
    config.depth_topic = options.take("depth").value_or("");
    config.info_topic = options.take("info").value_or("");
    config.gt_frame = options.take("gt_frame").value_or(config.gt_frame);
    config.world_frame = options.take("world_frame").value_or(config.world_frame);
    config.max_dt_s = options.takeDouble("max_dt").value_or(config.max_dt_s);
    options.requireAllTaken(
        {"image", "depth", "info", "gt_frame", "world_frame", "max_dt", "frames", "stride"});
    return std::make_unique<BagDataset>(config);
  }
  if (kind == "sim") {
    // Everything but the common slice options goes to the scene; "frames=N" (no colon) is the
    // scene's own frame count, "frames=A:B" a slice.
    std::string sim_options = options.path();
    for (const auto& item : options.remaining()) {
      sim_options += (sim_options.empty() ? "" : ",") + item;
    }
    for (const auto& item : options.remaining()) options.take(item.substr(0, item.find('=')));
    return sim::makeSimDataset(sim_options);
  }
  throw Error("dataset spec '" + options.spec() + "': unknown kind '" + kind +
              "' (valid: " + kKinds + ")");
}

std::size_t parseCount(const std::string& text, const std::string& spec, const char* what) {
  char* end = nullptr;
  const long value = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || value < 0) {
    throw Error("dataset spec '" + spec + "': " + what + " expects a non-negative integer, got '" +
                text + "'");
  }
  return static_cast<std::size_t>(value);
}

}  // namespace

std::unique_ptr<Dataset> openDataset(const std::string& spec) {
  auto options = DatasetOptions::parse(spec);
  // The common options are taken first so that readers only see their own.
  std::optional<std::string> frames;
  if (options.has("frames")) {
    const auto value = options.take("frames");
    if (value->find(':') != std::string::npos || options.kind() != "sim") {
      frames = value;
    } else {
      options = DatasetOptions::parse(spec);  // the scene's frame count: leave it in place
    }
  }
  const auto stride_text = options.take("stride");
  auto source = openReader(options);

  std::size_t begin = 0;
  std::size_t end = std::numeric_limits<std::size_t>::max();
  std::size_t stride = 1;
  if (frames) {
    const auto colon = frames->find(':');
    if (colon == std::string::npos) {
      throw Error("dataset spec '" + spec + "': frames expects A:B (either may be empty), got '" +
                  *frames + "'");
    }
    const std::string a = frames->substr(0, colon);
    const std::string b = frames->substr(colon + 1);
    if (!a.empty()) begin = parseCount(a, spec, "frames start");
    if (!b.empty()) end = parseCount(b, spec, "frames end");
    if (end <= begin) {
      throw Error("dataset spec '" + spec + "': frames " + *frames + " is empty");
    }
  }
  if (stride_text) {
    stride = parseCount(*stride_text, spec, "stride");
    if (stride == 0) throw Error("dataset spec '" + spec + "': stride must be >= 1");
  }
  if (!frames && stride == 1) return source;
  if (begin >= source->size()) {
    throw Error("dataset spec '" + spec + "': frames start " + std::to_string(begin) +
                " is past the end of " + source->description());
  }
  return std::make_unique<internal::SlicedDataset>(std::move(source), begin, end, stride);
}

}  // namespace carve::dataset
