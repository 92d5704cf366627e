// carve_offline: the whole pipeline without a ROS master on a dataset, with any engine.
//   scripts/carve offline --dataset SPEC [--engine groundtruth|tiny|network] --out OUT [...]
// Writes trajectory.tum (+ groundtruth.tum), depth/NNNNNN.png (16-bit mm), intrinsics.json,
// cloud.ply, map.bt, report.json (ATE, Chamfer, depth abs-rel, intrinsics mode and focal error)
// and overview.png. Ctrl-C stops early and still writes them.

#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/log.h"
#include "offline_runner.h"

namespace {

volatile std::sig_atomic_t g_interrupted = 0;
void onSignal(int) { g_interrupted = 1; }

void usage(std::ostream& out) {
  out << R"(usage: scripts/carve offline --dataset SPEC --out DIR [options]

  --dataset SPEC      sim[:options] | 7scenes:DIR | tum:DIR | images:DIR | bag:FILE[,image=/topic,...]
  --out DIR           output folder (created)
  --engine E          groundtruth (dataset depth + poses) | tiny (the parity fixture's network) |
                      network (--weights) [default: groundtruth when the dataset has ground truth]
  --weights W --config C --key-mapping M --device cpu|cuda --dtype fp32|bf16|fp16 --threads N
  --corrupt STR       groundtruth engine corruption, e.g. depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=1;
                      keys depth trans rot fov holes lowconf outliers drift_rot drift_scale seed
                      sim3 (README, `~corrupt`)
  --window N|auto --overlap K      window size and shared frames [16 / 4]; auto: the largest
                                   window whose predicted peak fits in the free memory
  --keyframe-disparity PX          keyframe gate (px at 518 width; 0 = every frame) [0]
  --align METHOD                   window alignment (see README) [median_scale_points]
  --overlap-policy P               a frame two windows saw: first | latest | best_confidence |
                                   fuse (the mean of their poses) [fuse]
  --scale-mode none|fixed|metric_depth|external_trajectory  [none; the last two use the dataset's ground truth]
  --fixed-scale X
  --map-alignment gravity|camera   map frame: z up at the first camera, or its optical frame [gravity]
  --intrinsics estimated|calibrated|auto
                      the network's own camera, or the dataset's intrinsics as each frame's
                      calibration (calibrated: a frame without them rejects its window; auto:
                      calibrated where the dataset has them) [estimated]
  --calibrated-depth keep_depth|focal_ratio
                      how a calibrated prediction is re-expressed: keep the network's depth and
                      rescale its points' x/y, or scale depth by f_calibrated / f_network
                      [keep_depth]
  --frames A:B        only frames A (inclusive) to B (exclusive)
  --resolution M      OctoMap voxel size in metres [0.05]   --max-range M  [4.0]
  --octomap FILE      where to write the map [OUT/map.bt]   --no-map  skip the OctoMap
  --loop-closure on|off
                      close loops on revisits (pose graph; report.json "loops") [on]
  --relevel on|off    re-estimate the gravity map's up from the horizontal surfaces seen so
                      far and re-level once it has moved (report.json "map_up") [on]
  --no-depth          do not write depth PNGs
  --quiet             no progress bar
)";
}

}  // namespace

int main(int argc, char** argv) {
  carve::tools::OfflineOptions options;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw carve::Error("option " + arg + " needs a value");
        return argv[++i];
      };
      if (arg == "-h" || arg == "--help") {
        usage(std::cout);
        return 0;
      } else if (arg == "--dataset")
        options.dataset = value();
      else if (arg == "--out")
        options.out = value();
      else if (arg == "--engine")
        options.engine = value();
      else if (arg == "--weights")
        options.spec.weights = value();
      else if (arg == "--config")
        options.spec.config = value();
      else if (arg == "--key-mapping")
        options.spec.key_mapping = value();
      else if (arg == "--device")
        options.spec.device = value();
      else if (arg == "--dtype")
        options.spec.dtype = value();
      else if (arg == "--threads")
        options.spec.threads = std::stoi(value());
      else if (arg == "--corrupt")
        options.spec.corrupt = value();
      else if (arg == "--window") {
        const std::string window = value();
        options.window_auto = window == "auto";
        if (!options.window_auto) options.window = std::stoi(window);
      } else if (arg == "--overlap")
        options.overlap = std::stoi(value());
      else if (arg == "--keyframe-disparity")
        options.keyframe_disparity_px = std::stod(value());
      else if (arg == "--align")
        options.align = value();
      else if (arg == "--overlap-policy")
        options.overlap_policy = value();
      else if (arg == "--scale-mode")
        options.scale_mode = value();
      else if (arg == "--map-alignment")
        options.map_alignment = value();
      else if (arg == "--intrinsics")
        options.intrinsics = value();
      else if (arg == "--calibrated-depth")
        options.calibrated_depth = value();
      else if (arg == "--fixed-scale")
        options.fixed_scale = std::stod(value());
      else if (arg == "--frames")
        options.frames = value();
      else if (arg == "--resolution")
        options.resolution_m = std::stod(value());
      else if (arg == "--max-range")
        options.max_range_m = std::stod(value());
      else if (arg == "--octomap")
        options.octomap = value();
      else if (arg == "--loop-closure") {
        const std::string v = value();
        if (v != "on" && v != "off")
          throw carve::Error("--loop-closure expects on or off, got '" + v + "'");
        options.loop_closure = v == "on";
      } else if (arg == "--relevel") {
        const std::string v = value();
        if (v != "on" && v != "off")
          throw carve::Error("--relevel expects on or off, got '" + v + "'");
        options.relevel = v == "on";
      } else if (arg == "--no-map")
        options.map = false;
      else if (arg == "--no-depth")
        options.write_depth = false;
      else if (arg == "--quiet")
        options.progress = false;
      else {
        std::cerr << "offline: unknown option '" << arg << "'\n";
        usage(std::cerr);
        return 2;
      }
    }
    if (options.dataset.empty() || options.out.empty()) {
      std::cerr << "offline: --dataset and --out are required\n";
      usage(std::cerr);
      return 2;
    }
  } catch (const std::exception& e) {
    std::cerr << "offline: " << e.what() << "\n";
    usage(std::cerr);
    return 2;
  }

  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  try {
    carve::tools::OfflineRunner runner(options);
    const carve::tools::OfflineSummary summary = runner.run([] { return g_interrupted != 0; });
    std::cout << summary.text << std::flush;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "offline: error: " << e.what() << "\n";
    return 1;
  }
}
