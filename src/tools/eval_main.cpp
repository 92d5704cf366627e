// carve_eval: the paper's metrics on files (DESIGN.md §5). One JSON object on stdout; usage
// errors exit 2, unreadable or malformed input exits 1 with one line naming the file.
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <map>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/eval/cloud_metrics.h"
#include "carve_ros/core/eval/fov_metrics.h"
#include "carve_ros/core/eval/map_up.h"
#include "carve_ros/core/eval/ply.h"
#include "carve_ros/core/eval/trajectory_metrics.h"
#include "carve_ros/core/eval/tum_trajectory.h"
#include "carve_ros/core/eval/video_depth_metrics.h"

namespace {

using nlohmann::json;

constexpr const char* kUsage = R"(usage: carve eval <metric> [options]   (prints one JSON object)
  ate   --gt G.tum --est E.tum [--align sim3|se3|none] [--max-dt 0.02]
        -> rmse, mean, median, max, scale, pairs
  rpe   --gt G.tum --est E.tum [--delta 1] [--align sim3|se3|none] [--max-dt 0.02]
        -> trans_rmse, rot_rmse_deg, pairs   (delta in frames)
  depth --gt DIR --pred DIR [--align sequence|frame|none]
        -> abs_rel, delta1, frames, pixels   (16-bit PNG mm or float TIFF/EXR m, by file name)
  cloud --gt A.ply --pred B.ply [--voxel 0.02] [--align sim3|none]
        -> accuracy, completion, chamfer_l1, fscore_5cm, fscore_25cm, fscore_50cm,
           points_gt, points_pred
  fov   --gt G.json --pred P.json
        -> fov_rel
  up    --dataset SPEC --est E.tum [--max-dt 0.02] [--stride 4] [--stamp-offset 0]
        -> error_deg (the map's z against the true up: the dominant horizontal surfaces of the
           dataset's ground-truth depth), pairs   (SPEC as scripts/carve offline --dataset;
           --stamp-offset: seconds added to its stamps, 1 for a bag made by make-bag from it)
)";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// --key value pairs; every key must be in `allowed`, `required` ones present.
std::map<std::string, std::string> parseFlags(int argc, char** argv,
                                              const std::set<std::string>& allowed,
                                              const std::set<std::string>& required) {
  std::map<std::string, std::string> flags;
  for (int i = 2; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("--", 0) != 0) throw UsageError("unexpected argument '" + arg + "'");
    std::string key = arg.substr(2), value;
    const auto eq = key.find('=');
    if (eq != std::string::npos) {
      value = key.substr(eq + 1);
      key = key.substr(0, eq);
    } else {
      if (i + 1 >= argc) throw UsageError("--" + key + " needs a value");
      value = argv[++i];
    }
    if (!allowed.count(key)) throw UsageError("unknown option --" + key);
    if (flags.count(key)) throw UsageError("--" + key + " given twice");
    flags[key] = value;
  }
  for (const auto& key : required) {
    if (!flags.count(key)) throw UsageError("missing --" + key);
  }
  return flags;
}

double parseDouble(const std::string& key, const std::string& text) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(value)) {
    throw UsageError("--" + key + " expects a number, got '" + text + "'");
  }
  return value;
}

// Enum parsers throw carve::Error on a bad name: on the command line that is a usage error.
template <typename F>
auto parseChoice(F parse, const std::string& text) {
  try {
    return parse(text);
  } catch (const carve::Error& e) {
    throw UsageError(e.what());
  }
}

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json runAte(int argc, char** argv) {
  auto f = parseFlags(argc, argv, {"gt", "est", "align", "max-dt"}, {"gt", "est"});
  const auto align =
      parseChoice(carve::eval::parseTrajectoryAlignment, f.count("align") ? f["align"] : "sim3");
  const double max_dt = f.count("max-dt") ? parseDouble("max-dt", f["max-dt"]) : 0.02;
  const auto gt = carve::eval::readTumTrajectory(f["gt"]);
  const auto est = carve::eval::readTumTrajectory(f["est"]);
  const auto r = carve::eval::computeAte(gt, est, align, max_dt);
  return {{"metric", "ate"},    {"align", carve::eval::toString(align)},
          {"rmse", r.rmse},     {"mean", r.mean},
          {"median", r.median}, {"max", r.max},
          {"scale", r.scale},   {"pairs", r.pairs}};
}

json runRpe(int argc, char** argv) {
  auto f = parseFlags(argc, argv, {"gt", "est", "delta", "align", "max-dt"}, {"gt", "est"});
  const auto align =
      parseChoice(carve::eval::parseTrajectoryAlignment, f.count("align") ? f["align"] : "sim3");
  const double max_dt = f.count("max-dt") ? parseDouble("max-dt", f["max-dt"]) : 0.02;
  const double delta = f.count("delta") ? parseDouble("delta", f["delta"]) : 1.0;
  if (delta < 1.0 || delta != std::floor(delta)) {
    throw UsageError("--delta expects a whole number of frames >= 1");
  }
  const auto gt = carve::eval::readTumTrajectory(f["gt"]);
  const auto est = carve::eval::readTumTrajectory(f["est"]);
  const auto r = carve::eval::computeRpe(gt, est, static_cast<int>(delta), align, max_dt);
  return {{"metric", "rpe"},
          {"align", carve::eval::toString(align)},
          {"delta", static_cast<int>(delta)},
          {"trans_rmse", r.trans_rmse},
          {"rot_rmse_deg", r.rot_rmse_deg},
          {"pairs", r.pairs}};
}

json runDepth(int argc, char** argv) {
  auto f = parseFlags(argc, argv, {"gt", "pred", "align"}, {"gt", "pred"});
  const auto align =
      parseChoice(carve::eval::parseDepthAlignment, f.count("align") ? f["align"] : "sequence");
  const auto r = carve::eval::evaluateDepthFolders(f["gt"], f["pred"], align);
  return {{"metric", "depth"},
          {"align", carve::eval::toString(align)},
          {"abs_rel", r.metrics.abs_rel},
          {"delta1", r.metrics.delta1},
          {"frames", r.metrics.frames},
          {"pixels", r.metrics.pixels},
          {"scale", r.metrics.scale},
          {"unmatched_gt", r.unmatched_gt}};
}

json runCloud(int argc, char** argv) {
  auto f = parseFlags(argc, argv, {"gt", "pred", "voxel", "align"}, {"gt", "pred"});
  carve::eval::CloudEvalConfig config;
  config.alignment =
      parseChoice(carve::eval::parseCloudAlignment, f.count("align") ? f["align"] : "sim3");
  if (f.count("voxel")) config.voxel_m = parseDouble("voxel", f["voxel"]);
  if (const auto error = config.validate(); !error.empty()) throw UsageError(error);
  const auto gt = carve::eval::readPly(f["gt"]);
  const auto pred = carve::eval::readPly(f["pred"]);
  const auto r = carve::eval::evaluateClouds(gt, pred, config);
  return {
      {"metric", "cloud"},          {"align", r.alignment_method},  {"voxel", config.voxel_m},
      {"accuracy", r.accuracy},     {"completion", r.completion},   {"chamfer_l1", r.chamfer_l1},
      {"fscore_5cm", r.fscore_5cm}, {"fscore_25cm", r.fscore_25cm}, {"fscore_50cm", r.fscore_50cm},
      {"points_gt", r.points_gt},   {"points_pred", r.points_pred}, {"scale", r.S_gt_pred.scale}};
}

json runFov(int argc, char** argv) {
  auto f = parseFlags(argc, argv, {"gt", "pred"}, {"gt", "pred"});
  const auto r = carve::eval::evaluateFov(carve::eval::readFovJson(f["gt"]),
                                          carve::eval::readFovJson(f["pred"]));
  return {{"metric", "fov"},
          {"fov_rel", r.fov_rel},
          {"fov_rel_x", number(r.fov_rel_x)},
          {"fov_rel_y", number(r.fov_rel_y)},
          {"frames", r.frames}};
}

json runUp(int argc, char** argv) {
  auto f = parseFlags(argc, argv, {"dataset", "est", "max-dt", "stride", "stamp-offset"},
                      {"dataset", "est"});
  const double offset_s =
      f.count("stamp-offset") ? parseDouble("stamp-offset", f["stamp-offset"]) : 0.0;
  const double max_dt = f.count("max-dt") ? parseDouble("max-dt", f["max-dt"]) : 0.02;
  const double stride_value = f.count("stride") ? parseDouble("stride", f["stride"]) : 4.0;
  if (stride_value < 1.0 || stride_value != std::floor(stride_value))
    throw UsageError("--stride expects a whole number of pixels >= 1");
  const int stride = static_cast<int>(stride_value);
  const auto est = carve::eval::readTumTrajectory(f["est"]);
  const auto dataset = carve::dataset::openDataset(f["dataset"]);
  std::vector<cv::Mat> depth;
  std::vector<Eigen::Isometry3d> gt_poses;
  carve::Trajectory gt;
  carve::geometry::PinholeCamera camera;
  for (std::size_t i = 0; i < dataset->size(); ++i) {
    const carve::Frame frame = dataset->frame(i);
    const auto& truth = frame.ground_truth;
    if (truth.depth_m.empty() || !truth.T_W_C || !truth.camera) {
      throw carve::Error(dataset->description() + " frame " + std::to_string(i) +
                         ": no ground-truth depth, pose and camera (up needs all three)");
    }
    // Every stride-th pixel: the surfaces' normals need no more.
    depth.push_back(carve::eval::subsampleDepth(truth.depth_m, stride));
    camera = truth.camera->scaled(1.0 / stride, 1.0 / stride, depth.back().cols, depth.back().rows);
    gt_poses.push_back(*truth.T_W_C);
    gt.push_back({frame.stamp_ns * 1e-9 + offset_s, *truth.T_W_C});
  }
  std::vector<Eigen::Isometry3d> gt_matched, est_matched;
  for (const auto& [a, b] : carve::eval::associate(gt, est, max_dt)) {
    gt_matched.push_back(gt[a].T_W_C);
    est_matched.push_back(est[b].T_W_C);
  }
  if (gt_matched.empty()) {
    throw carve::Error(f["est"] + ": no pose within " + std::to_string(max_dt) +
                       " s of any frame of " + dataset->description());
  }
  const Eigen::Vector3d up = carve::eval::trueUp(depth, camera, gt_poses);
  const Eigen::Matrix3d R_gt_map = carve::eval::mapOrientation(gt_matched, est_matched);
  return {{"metric", "up"},
          {"error_deg", carve::eval::mapUpErrorDeg(R_gt_map, up)},
          {"pairs", gt_matched.size()},
          {"frames", gt_poses.size()},
          {"true_up", {up.x(), up.y(), up.z()}}};
}

}  // namespace

int main(int argc, char** argv) {
  const std::map<std::string, json (*)(int, char**)> commands = {
      {"ate", runAte},     {"rpe", runRpe}, {"depth", runDepth},
      {"cloud", runCloud}, {"fov", runFov}, {"up", runUp}};
  if (argc >= 2 && (std::string(argv[1]) == "-h" || std::string(argv[1]) == "--help")) {
    std::cout << kUsage;
    return 0;
  }
  if (argc < 2 || !commands.count(argv[1])) {
    std::cerr << (argc < 2 ? "carve eval: missing metric\n"
                           : "carve eval: unknown metric '" + std::string(argv[1]) + "'\n")
              << kUsage;
    return 2;
  }
  try {
    const json result = commands.at(argv[1])(argc, argv);
    std::cout << result.dump() << std::endl;
    return 0;
  } catch (const UsageError& e) {
    std::cerr << "carve eval " << argv[1] << ": " << e.what() << "\n" << kUsage;
    return 2;
  } catch (const carve::Error& e) {
    std::cerr << "carve eval " << argv[1] << ": error: " << e.what() << "\n";
    return 1;
  }
}
