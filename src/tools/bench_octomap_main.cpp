// carve_bench_octomap: our OctomapIntegrator against plain OcTree::insertPointCloud (the
// octomap_server algorithm) on a dataset with ground-truth depth and poses, in one run.
//   carve_bench_octomap --dataset 7scenes:DIR [--frames 30] [--frame-step K] [--resolution 0.05]
//                       [--max-range 4] [--threads 2] [--pixel-stride 1]
// Human lines on stderr; the last stdout line is one JSON object.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <octomap/OcTree.h>
#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/mapping/map_agreement.h"
#include "carve_ros/core/mapping/octomap_integrator.h"
#include "carve_ros/core/mapping/octomap_mapper.h"
#include "carve_ros/core/mapping/point_cloud.h"

namespace {

using carve::mapping::PointCloud;
using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string loadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

struct Options {
  std::string dataset;
  int frames = 30;
  int frame_step = 0;  // 0: spread the frames over the whole sequence
  double resolution_m = 0.05;
  double max_range_m = 4.0;
  int threads = 2;
  int pixel_stride = 1;
};

void usage() {
  std::cerr << "usage: carve_bench_octomap --dataset 7scenes:DIR [--frames 30] [--frame-step K]\n"
               "         [--resolution 0.05] [--max-range 4] [--threads 2] [--pixel-stride 1]\n";
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw carve::Error("option " + arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--dataset")
      o.dataset = value();
    else if (arg == "--frames")
      o.frames = std::stoi(value());
    else if (arg == "--frame-step")
      o.frame_step = std::stoi(value());
    else if (arg == "--resolution")
      o.resolution_m = std::stod(value());
    else if (arg == "--max-range")
      o.max_range_m = std::stod(value());
    else if (arg == "--threads")
      o.threads = std::stoi(value());
    else if (arg == "--pixel-stride")
      o.pixel_stride = std::stoi(value());
    else if (arg == "-h" || arg == "--help") {
      usage();
      std::exit(0);
    } else {
      throw carve::Error("unknown option '" + arg + "'");
    }
  }
  if (o.dataset.empty()) throw carve::Error("--dataset is required (e.g. 7scenes:DIR)");
  if (o.frames < 1) throw carve::Error("--frames must be >= 1");
  return o;
}

struct Keyframe {
  PointCloud cloud_C;
  PointCloud cloud_W;
  Eigen::Isometry3d T_W_C;
};

Keyframe loadFrame(const carve::dataset::Dataset& dataset, std::size_t index, int pixel_stride) {
  const carve::Frame frame = dataset.frame(index);
  const auto& gt = frame.ground_truth;
  if (gt.depth_m.empty() || !gt.T_W_C || !gt.camera) {
    throw carve::Error("frame " + frame.name + " lacks ground-truth depth, pose or camera");
  }
  Keyframe k;
  k.cloud_C = carve::mapping::depthToPointCloud(gt.depth_m, *gt.camera, cv::Mat(), pixel_stride);
  k.T_W_C = *gt.T_W_C;
  k.cloud_W = k.cloud_C.transformed(k.T_W_C);
  return k;
}

// Fraction of occupied voxels with a surface point (from frames not integrated) within one
// voxel (their 27-neighbourhood).
double occupiedNearSurface(const octomap::AbstractOccupancyOcTree& map,
                           const std::vector<Keyframe>& surface_frames) {
  const auto* tree = dynamic_cast<const octomap::OcTree*>(&map);
  if (tree == nullptr || surface_frames.empty()) return -1.0;
  octomap::KeySet surface;
  for (const auto& f : surface_frames) {
    for (const auto& p : f.cloud_W.points) {
      octomap::OcTreeKey key;
      if (tree->coordToKeyChecked(octomap::point3d(p.x(), p.y(), p.z()), key)) surface.insert(key);
    }
  }
  std::size_t occupied = 0, near = 0;
  for (auto it = tree->begin_leafs(), end = tree->end_leafs(); it != end; ++it) {
    if (!tree->isNodeOccupied(*it)) continue;
    ++occupied;
    const octomap::OcTreeKey k = it.getKey();
    bool found = false;
    for (int dx = -1; dx <= 1 && !found; ++dx)
      for (int dy = -1; dy <= 1 && !found; ++dy)
        for (int dz = -1; dz <= 1 && !found; ++dz)
          found = surface.count(octomap::OcTreeKey(k[0] + dx, k[1] + dy, k[2] + dz)) > 0;
    if (found) ++near;
  }
  return occupied == 0 ? 0.0 : static_cast<double>(near) / occupied;
}

int run(const Options& o) {
  const std::string load_before = loadAverage();
  auto dataset = carve::dataset::openDataset(o.dataset);
  const std::size_t total = dataset->size();
  const int step = o.frame_step > 0
                       ? o.frame_step
                       : std::max(1, static_cast<int>(total / static_cast<std::size_t>(o.frames)));
  std::vector<std::size_t> indices;
  for (std::size_t i = 0; i < total && indices.size() < static_cast<std::size_t>(o.frames);
       i += step) {
    indices.push_back(i);
  }
  std::cerr << "dataset " << dataset->description() << ": " << indices.size() << " frames, step "
            << step << ", pixel stride " << o.pixel_stride << "\n";
  std::vector<Keyframe> frames;
  std::vector<Keyframe> surface_frames;  // half-way between integrated frames, for the GT check
  std::size_t total_points = 0;
  for (std::size_t index : indices) {
    frames.push_back(loadFrame(*dataset, index, o.pixel_stride));
    total_points += frames.back().cloud_W.size();
    if (step > 1 && index + step / 2 < total) {
      surface_frames.push_back(loadFrame(*dataset, index + step / 2, 2));
    }
  }
  std::cerr << "loaded " << total_points << " points (" << total_points / frames.size()
            << " per frame)\n";

  carve::mapping::OctomapIntegrator::Config config;
  config.resolution_m = o.resolution_m;
  config.max_range_m = o.max_range_m;
  config.num_threads = o.threads;

  // Baseline: OcTree::insertPointCloud, non-discretised, non-lazy (octomap_server's insertScan).
  octomap::OcTree baseline(o.resolution_m);
  baseline.setProbHit(config.prob_hit);
  baseline.setProbMiss(config.prob_miss);
  baseline.setClampingThresMin(config.clamping_min);
  baseline.setClampingThresMax(config.clamping_max);
  double baseline_s = 0.0;
  for (const auto& f : frames) {
    octomap::Pointcloud pc;
    pc.reserve(f.cloud_W.size());
    for (const auto& p : f.cloud_W.points) pc.push_back(p.x(), p.y(), p.z());
    const Eigen::Vector3d o_W = f.T_W_C.translation();
    const auto start = Clock::now();
    baseline.insertPointCloud(pc, octomap::point3d(o_W.x(), o_W.y(), o_W.z()), o.max_range_m, false,
                              false);
    baseline_s += secondsSince(start);
  }
  std::cerr << "baseline insertPointCloud: " << baseline_s * 1e3 / frames.size() << " ms/frame, "
            << total_points / baseline_s << " points/s\n";

  // Ours, frame by frame as the nodelet feeds it.
  carve::mapping::OctomapIntegrator ours(config);
  double ours_s = 0.0;
  carve::mapping::IntegrationStats ours_counts;
  for (const auto& f : frames) {
    const auto start = Clock::now();
    ours_counts += ours.integrate(f.cloud_W, f.T_W_C.translation());
    ours_s += secondsSince(start);
  }
  std::cerr << "ours per frame: " << ours_counts.points_used / frames.size() << " points used, "
            << ours_counts.rays / frames.size() << " rays, "
            << ours_counts.free_updates / frames.size() << " free and "
            << ours_counts.occupied_updates / frames.size() << " occupied voxel updates\n";
  const auto stats = ours.stats();
  std::cerr << "ours (" << o.threads << " threads): " << ours_s * 1e3 / frames.size()
            << " ms/frame, " << total_points / ours_s << " points/s; " << stats.toString() << "\n";

  // The same with one thread, to show what the threads add.
  carve::mapping::OctomapIntegrator::Config single = config;
  single.num_threads = 1;
  carve::mapping::OctomapIntegrator ours_single(single);
  double single_s = 0.0;
  for (const auto& f : frames) {
    const auto start = Clock::now();
    ours_single.integrate(f.cloud_W, f.T_W_C.translation());
    single_s += secondsSince(start);
  }
  std::cerr << "ours (1 thread): " << single_s * 1e3 / frames.size() << " ms/frame, "
            << total_points / single_s << " points/s\n";

  const auto agreement = carve::mapping::compareMaps(ours.tree(), baseline);
  std::cerr << "ours vs baseline: " << agreement.toString() << "\n";
  const double near_surface = occupiedNearSurface(ours.tree(), surface_frames);
  const double near_surface_baseline = occupiedNearSurface(baseline, surface_frames);
  std::cerr << "occupied voxels within one voxel of a surface point of the in-between frames: ours "
            << near_surface * 100.0 << "%, baseline " << near_surface_baseline * 100.0 << "%\n";

  // Correctable map: insert keyframes (stored clouds), move every pose, time the rebuild.
  carve::mapping::OctomapMapper::Config mapper_config;
  mapper_config.integrator = config;
  carve::mapping::OctomapMapper mapper(mapper_config);
  double mapper_s = 0.0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const auto start = Clock::now();
    mapper.insertKeyframe(static_cast<carve::mapping::KeyframeId>(i), frames[i].cloud_C,
                          frames[i].T_W_C);
    mapper_s += secondsSince(start);
  }
  const auto mapper_agreement = mapper.withMap([&](const carve::mapping::OctomapIntegrator& m) {
    return carve::mapping::compareMaps(m.tree(), baseline);
  });
  std::map<carve::mapping::KeyframeId, Eigen::Isometry3d> moved;
  const Eigen::Isometry3d correction(Eigen::Translation3d(0.02, -0.01, 0.0) *
                                     Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitZ()));
  for (std::size_t i = 0; i < frames.size(); ++i) {
    moved[static_cast<carve::mapping::KeyframeId>(i)] = correction * frames[i].T_W_C;
  }
  const auto rebuild_start = Clock::now();
  mapper.updatePoses(moved);
  mapper.waitForRebuild();
  const double rebuild_s = secondsSince(rebuild_start);
  const std::size_t store_bytes = mapper.storeMemoryBytes();
  const std::size_t stored_points = mapper.storedPoints();
  std::cerr << "mapper (stored, decimated clouds): " << mapper_s * 1e3 / frames.size()
            << " ms/keyframe, vs baseline " << mapper_agreement.toString() << "\n";
  std::cerr << "rebuild after moving " << frames.size() << " keyframes: " << rebuild_s * 1e3
            << " ms; store " << stored_points << " points, " << store_bytes << " bytes ("
            << store_bytes / frames.size() << " per keyframe)\n";

  const double bytes_per_voxel = stats.bytesPerKnownVoxel();
  ours.prune();
  const double pruned_bytes_per_voxel = ours.stats().bytesPerKnownVoxel();
  const std::string load_after = loadAverage();
  std::cerr << "memory: " << bytes_per_voxel << " bytes per known voxel (" << bytes_per_voxel
            << " MB per million voxels), " << pruned_bytes_per_voxel
            << " after prune(); load average before " << load_before << ", after " << load_after
            << "\n";

  nlohmann::json j;
  j["dataset"] = dataset->description();
  j["frames"] = frames.size();
  j["points_per_frame"] = total_points / frames.size();
  j["resolution"] = o.resolution_m;
  j["max_range"] = o.max_range_m;
  j["threads"] = o.threads;
  j["ours_points_per_s"] = total_points / ours_s;
  j["baseline_points_per_s"] = total_points / baseline_s;
  j["ours_ms_per_frame"] = ours_s * 1e3 / frames.size();
  j["baseline_ms_per_frame"] = baseline_s * 1e3 / frames.size();
  j["ours_rays_per_frame"] = ours_counts.rays / frames.size();
  j["ours_1thread_points_per_s"] = total_points / single_s;
  j["speedup"] = baseline_s / ours_s;
  j["agreement"] = agreement.fraction();
  j["mapper_agreement"] = mapper_agreement.fraction();
  j["occupied_near_surface"] = near_surface;
  j["baseline_occupied_near_surface"] = near_surface_baseline;
  j["rebuild_ms"] = rebuild_s * 1e3;
  j["rebuild_ms_per_keyframe"] = rebuild_s * 1e3 / frames.size();
  j["known_voxels"] = stats.known_voxels;
  j["bytes_per_voxel"] = bytes_per_voxel;
  j["mb_per_million_voxels"] = bytes_per_voxel;
  j["bytes_per_voxel_pruned"] = pruned_bytes_per_voxel;
  j["store_bytes_per_keyframe"] = store_bytes / frames.size();
  j["load_before"] = load_before;
  j["load_after"] = load_after;
  std::cout << j.dump() << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse(argc, argv));
  } catch (const std::exception& e) {
    std::cerr << "carve_bench_octomap: " << e.what() << "\n";
    usage();
    return 2;
  }
}
