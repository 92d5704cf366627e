// carve_bench_octomap: our OctomapIntegrator against plain OcTree::insertPointCloud (the
// octomap_server algorithm) on a dataset with ground-truth depth and poses, in one run.
//   carve_bench_octomap --dataset 7scenes:DIR [--frames 30] [--frame-step K] [--resolution 0.05]
//                       [--max-range 4] [--threads 2] [--pixel-stride 1]
// --publish: the map publisher instead (no dataset: a synthetic walk through random rooms grows
// the map to --target-voxels); see runPublishBench below.
// --rebuild: the correctable map after a loop closure, as OctomapNodelet runs it: every keyframe of
// a dataset inserted, then all re-posed at once, timing the background rebuild while further
// keyframes (the first frames again: a revisit) keep coming; see runRebuildBench below.
// Human lines on stderr; the last stdout line is one JSON object.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <octomap/OcTree.h>
#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/mapping/ground_level.h"
#include "carve_ros/core/mapping/incremental_map_renderer.h"
#include "carve_ros/core/mapping/map_agreement.h"
#include "carve_ros/core/mapping/map_serialization.h"
#include "carve_ros/core/mapping/map_stats.h"
#include "carve_ros/core/mapping/occupied_voxels.h"
#include "carve_ros/core/mapping/octomap_integrator.h"
#include "carve_ros/core/mapping/octomap_mapper.h"
#include "carve_ros/core/mapping/point_cloud.h"
#include "carve_ros/core/mapping/projected_map.h"

namespace {

using carve::PointCloud;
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
  std::cerr
      << "usage: carve_bench_octomap --dataset 7scenes:DIR [--frames 30] [--frame-step K]\n"
         "         [--resolution 0.05] [--max-range 4] [--threads 2] [--pixel-stride 1]\n"
         "       carve_bench_octomap --publish [--help for its options]\n"
         "       carve_bench_octomap --rebuild --dataset 7scenes:DIR [--help for its options]\n";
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

// A frame's ground-truth depth as a camera-frame cloud, with its ground-truth pose.
Keyframe loadCameraFrame(const carve::dataset::Dataset& dataset, std::size_t index,
                         int pixel_stride) {
  const carve::Frame frame = dataset.frame(index);
  const auto& gt = frame.ground_truth;
  if (gt.depth_m.empty() || !gt.T_W_C || !gt.camera) {
    throw carve::Error("frame " + frame.name + " lacks ground-truth depth, pose or camera");
  }
  Keyframe k;
  k.cloud_C = carve::mapping::depthToPointCloud(gt.depth_m, *gt.camera, cv::Mat(), pixel_stride);
  k.T_W_C = *gt.T_W_C;
  return k;
}

Keyframe loadFrame(const carve::dataset::Dataset& dataset, std::size_t index, int pixel_stride) {
  Keyframe k = loadCameraFrame(dataset, index, pixel_stride);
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

// ---- --publish: the map publisher's cost as the map grows ----------------------------------

struct PublishOptions {
  double target_voxels = 1e6;
  double resolution_m = 0.05;
  double max_range_m = 4.0;
  int threads = 2;
  int width = 320, height = 240;  // synthetic depth image (a 640x480 camera at stride 2)
  int publish_every = 10;         // scans per publish cycle (10 Hz clouds, 1 Hz publishing)
  double step_m = 0.1;            // camera motion per scan
  unsigned seed = 1;
  int max_scans = 3000;
};

void publishUsage() {
  std::cerr << "usage: carve_bench_octomap --publish [--target-voxels 1e6] [--resolution 0.05]\n"
               "         [--max-range 4] [--threads 2] [--width 320] [--height 240]\n"
               "         [--publish-every 10] [--step 0.1] [--seed 1]\n";
}

PublishOptions parsePublish(int argc, char** argv) {
  PublishOptions o;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw carve::Error("option " + arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--publish") continue;
    if (arg == "--target-voxels")
      o.target_voxels = std::stod(value());
    else if (arg == "--resolution")
      o.resolution_m = std::stod(value());
    else if (arg == "--max-range")
      o.max_range_m = std::stod(value());
    else if (arg == "--threads")
      o.threads = std::stoi(value());
    else if (arg == "--width")
      o.width = std::stoi(value());
    else if (arg == "--height")
      o.height = std::stoi(value());
    else if (arg == "--publish-every")
      o.publish_every = std::stoi(value());
    else if (arg == "--step")
      o.step_m = std::stod(value());
    else if (arg == "--seed")
      o.seed = static_cast<unsigned>(std::stoul(value()));
    else if (arg == "-h" || arg == "--help") {
      publishUsage();
      std::exit(0);
    } else {
      throw carve::Error("--publish: unknown option '" + arg + "'");
    }
  }
  if (!(o.target_voxels >= 1e5)) throw carve::Error("--target-voxels must be >= 1e5");
  if (o.width < 8 || o.height < 8) throw carve::Error("--width / --height must be >= 8");
  if (o.publish_every < 1) throw carve::Error("--publish-every must be >= 1");
  if (!(o.step_m > 0.0)) throw carve::Error("--step must be > 0");
  return o;
}

// A row of rooms along +x, each of random length and width, joined by doors at y = 0, with a
// floor and a ceiling: axis-aligned rectangles, rendered exactly by ray casting. Offsets keep
// surfaces off voxel borders.
class RandomRooms {
 public:
  RandomRooms(unsigned seed, double length_m) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> room_length(3.0, 5.0), half_width(1.5, 2.5);
    double x = -1.01;
    wall(0, x, -3.0, 3.0, floor_z_, ceiling_z_);  // the back wall
    while (x < length_m) {
      const double x1 = x + room_length(rng);
      const double h = half_width(rng) + 0.01;
      wall(1, -h, x, x1, floor_z_, ceiling_z_);
      wall(1, h, x, x1, floor_z_, ceiling_z_);
      wall(2, floor_z_, x, x1, -h, h);
      wall(2, ceiling_z_, x, x1, -h, h);
      // The cross wall to the next room, with a 1 m door.
      wall(0, x1, -3.0, -0.5, floor_z_, ceiling_z_);
      wall(0, x1, 0.5, 3.0, floor_z_, ceiling_z_);
      wall(0, x1, -0.5, 0.5, 2.1, ceiling_z_);
      x = x1;
    }
  }

  // Points (camera frame) of a pinhole camera T_W_C: first hit along each pixel's ray.
  PointCloud render(const Eigen::Isometry3d& T_W_C, int width, int height) const {
    PointCloud cloud_C;
    cloud_C.reserve(static_cast<std::size_t>(width) * height);
    const double f = 0.8 * width;  // ~64 degrees horizontal field of view
    const Eigen::Vector3d o = T_W_C.translation();
    for (int v = 0; v < height; ++v) {
      for (int u = 0; u < width; ++u) {
        const Eigen::Vector3d ray_C((u + 0.5 - 0.5 * width) / f, (v + 0.5 - 0.5 * height) / f, 1.0);
        const Eigen::Vector3d d = T_W_C.linear() * ray_C;
        double t = std::numeric_limits<double>::infinity();
        for (const Rect& r : rects_) {
          if (std::abs(d[r.axis]) < 1e-12) continue;
          const double s = (r.at - o[r.axis]) / d[r.axis];
          if (!(s > 1e-6 && s < t)) continue;
          const Eigen::Vector3d p = o + s * d;
          const int a = (r.axis + 1) % 3, b = (r.axis + 2) % 3;
          if (p[a] < r.lo[0] || p[a] > r.hi[0] || p[b] < r.lo[1] || p[b] > r.hi[1]) continue;
          t = s;
        }
        if (std::isfinite(t)) cloud_C.points.push_back((ray_C * t).cast<float>());
      }
    }
    return cloud_C;
  }

 private:
  struct Rect {
    int axis;             // the normal's axis
    double at;            // plane coordinate
    double lo[2], hi[2];  // extent along axes (axis+1)%3 and (axis+2)%3
  };
  // A rectangle normal to `axis` at `at`, spanning [a0, a1] and [b0, b1] along the two other axes
  // in x, y, z order.
  void wall(int axis, double at, double a0, double a1, double b0, double b1) {
    Rect r{axis, at, {0, 0}, {0, 0}};
    // The other axes in x, y, z order, mapped to (axis+1)%3, (axis+2)%3.
    const int first = axis == 0 ? 1 : 0, second = axis == 2 ? 1 : 2;
    const double lo_first = a0, hi_first = a1, lo_second = b0, hi_second = b1;
    const int a = (axis + 1) % 3;
    r.lo[a == first ? 0 : 1] = lo_first;
    r.hi[a == first ? 0 : 1] = hi_first;
    r.lo[a == second ? 0 : 1] = lo_second;
    r.hi[a == second ? 0 : 1] = hi_second;
    rects_.push_back(r);
  }

  double floor_z_ = 0.01, ceiling_z_ = 2.51;
  std::vector<Rect> rects_;
};

Eigen::Isometry3d cameraAt(double x, double yaw, double pitch, double z) {
  const Eigen::Vector3d forward(std::cos(yaw) * std::cos(pitch), std::sin(yaw) * std::cos(pitch),
                                std::sin(pitch));
  const Eigen::Vector3d cz = forward.normalized();
  const Eigen::Vector3d cx = cz.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d cy = cz.cross(cx);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = cx;
  T.linear().col(1) = cy;
  T.linear().col(2) = cz;
  T.translation() = Eigen::Vector3d(x, 0.0, z);
  return T;
}

// One full republish as octomap_server does it (and as MapPublisher did before the renderer),
// timed part by part on the map as it is.
struct FullRepublish {
  double binary_s = 0.0, full_s = 0.0, centers_s = 0.0, ground_s = 0.0, grid_s = 0.0, stats_s = 0.0;
  double serverStyle() const { return binary_s + full_s + centers_s; }
  double previousPublisher() const { return serverStyle() + ground_s + grid_s + stats_s; }
};

FullRepublish fullRepublish(const octomap::AbstractOccupancyOcTree& tree) {
  FullRepublish r;
  auto start = Clock::now();
  const auto binary = carve::mapping::serializeBinary(tree);
  r.binary_s = secondsSince(start);
  start = Clock::now();
  const auto full = carve::mapping::serializeFull(tree);
  r.full_s = secondsSince(start);
  start = Clock::now();
  const auto voxels = carve::mapping::collectOccupiedVoxels(tree);
  const auto centers = voxels.allCenters();  // octomap_point_cloud_centers
  r.centers_s = secondsSince(start);
  start = Clock::now();
  carve::mapping::ProjectionConfig projection;
  projection.ground_z_m = carve::mapping::estimateGroundLevel(tree);
  r.ground_s = secondsSince(start);
  start = Clock::now();
  const auto grid = carve::mapping::projectMap(tree, projection);
  r.grid_s = secondsSince(start);
  start = Clock::now();
  const auto stats = carve::mapping::computeMapStats(tree);
  r.stats_s = secondsSince(start);
  if (binary.data.empty() || full.data.empty() || stats.known_voxels == 0 || grid.empty() ||
      centers.empty()) {
    throw carve::Error("full republish of an empty map");
  }
  return r;
}

// CPU time of the calling thread: a publish cycle's cost without the time it was preempted by
// the inserting threads on a busy machine.
double threadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::min<double>(v.size() - 1, q * (v.size() - 1) + 0.5))];
}

int runPublishBench(int argc, char** argv) {
  const PublishOptions o = parsePublish(argc, argv);
  const std::string load_before = loadAverage();
  // Free space fills about (cross-section / voxel^2) voxels per voxel of corridor: plan enough
  // rooms for twice the target.
  const double length_m = 2.0 * o.target_voxels * std::pow(o.resolution_m, 3) / (4.0 * 2.5) + 10.0;
  const RandomRooms rooms(o.seed, length_m);

  carve::mapping::OctomapMapper::Config mapper_config;
  mapper_config.integrator.resolution_m = o.resolution_m;
  mapper_config.integrator.max_range_m = o.max_range_m;
  mapper_config.integrator.num_threads = o.threads;
  mapper_config.store.max_bytes = 64u << 20;
  carve::mapping::OctomapMapper mapper(mapper_config);
  carve::mapping::IncrementalMapRenderer renderer(carve::mapping::IncrementalMapRenderer::Config{});

  const std::vector<double> checkpoints = {1e5, 5e5, o.target_voxels};
  struct Checkpoint {
    std::size_t voxels = 0, scans = 0, blocks = 0, blocks_rendered = 0;
    int slices = 0;
    double new_s = 0.0, new_locked_s = 0.0, new_longest_lock_s = 0.0, new_assemble_s = 0.0;
    double new_cpu_s = 0.0;
    double scratch_s = 0.0;  // the renderer from nothing (after a rebuild, a prune)
    FullRepublish full;
    double full_cpu_s = 0.0;  // the whole previous publisher's work, thread CPU time
  };
  std::vector<Checkpoint> reached;

  // The publisher thread: one cycle per `publish_every` inserted scans, concurrent with them.
  std::mutex m;
  std::condition_variable cv;
  std::uint64_t cycles_requested = 0;
  bool done = false;
  std::atomic<std::size_t> known_voxels{0};
  std::atomic<int> baseline_epoch{0};  // odd while a full republish holds the map
  std::vector<double> cycle_s, cycle_cpu_s, cycle_lock_s;
  std::size_t next_checkpoint = 0;
  std::atomic<std::size_t> scans_done{0};
  std::thread publisher([&] {
    std::uint64_t served = 0;
    while (true) {
      {
        std::unique_lock<std::mutex> lock(m);
        cv.wait(lock, [&] { return done || cycles_requested > served; });
        if (done && cycles_requested == served) return;
        served = cycles_requested;
      }
      const auto start = Clock::now();
      const double cpu_start = threadCpuSeconds();
      const auto u = renderer.update(mapper);
      const double cpu_s = threadCpuSeconds() - cpu_start;
      const double total_s = secondsSince(start);
      if (!u.rendered) continue;
      const auto& r = renderer.rendering();
      cycle_s.push_back(total_s);
      cycle_cpu_s.push_back(cpu_s);
      cycle_lock_s.push_back(u.longest_slice_s);
      known_voxels = r.stats.known_voxels;
      if (next_checkpoint < checkpoints.size() &&
          r.stats.known_voxels >= checkpoints[next_checkpoint]) {
        Checkpoint c;
        c.voxels = r.stats.known_voxels;
        c.scans = scans_done;
        c.blocks = u.blocks;
        c.blocks_rendered = u.blocks_rendered;
        c.slices = u.slices;
        c.new_s = total_s;
        c.new_cpu_s = cpu_s;
        c.new_locked_s = u.locked_s;
        c.new_longest_lock_s = u.longest_slice_s;
        c.new_assemble_s = u.assemble_s;
        // The baselines, on the same map (the inserts wait for them: counted apart).
        baseline_epoch.fetch_add(1);
        mapper.withMap([&](const carve::mapping::OctomapIntegrator& map) {
          const double full_cpu_start = threadCpuSeconds();
          c.full = fullRepublish(map.tree());
          c.full_cpu_s = threadCpuSeconds() - full_cpu_start;
          carve::mapping::IncrementalMapRenderer scratch(
              carve::mapping::IncrementalMapRenderer::Config{});
          carve::mapping::MapChanges all;
          all.full = true;
          const auto scratch_start = Clock::now();
          scratch.update(map.tree(), all);
          c.scratch_s = secondsSince(scratch_start);
        });
        baseline_epoch.fetch_add(1);
        std::cerr << "at " << c.voxels << " voxels (" << c.scans << " scans, " << c.blocks
                  << " blocks): publish cycle " << c.new_cpu_s * 1e3 << " ms CPU, " << c.new_s * 1e3
                  << " ms wall (" << c.blocks_rendered << " blocks rendered in " << c.slices
                  << " slices, longest lock " << c.new_longest_lock_s * 1e3
                  << " ms), full republish " << c.full.serverStyle() * 1e3 << " ms (binary "
                  << c.full.binary_s * 1e3 << ", full " << c.full.full_s * 1e3 << ", centres "
                  << c.full.centers_s * 1e3 << "), previous publisher "
                  << c.full.previousPublisher() * 1e3 << " ms (" << c.full_cpu_s * 1e3
                  << " ms CPU), renderer from scratch " << c.scratch_s * 1e3 << " ms\n";
        reached.push_back(c);
        ++next_checkpoint;
      }
    }
  });

  double insert_s = 0.0, max_wait_s = 0.0, max_wait_baseline_s = 0.0;
  std::size_t scans = 0, points = 0;
  mapper.resetLockWaitStats();
  for (; scans < static_cast<std::size_t>(o.max_scans); ++scans) {
    if (next_checkpoint >= checkpoints.size()) break;  // read racily: only ends the loop late
    const double x = scans * o.step_m;
    const double yaw = 0.7 * std::sin(0.35 * scans);
    const Eigen::Isometry3d T = cameraAt(x, yaw, -0.25 + 0.1 * std::sin(0.5 * scans), 1.3);
    const PointCloud cloud_C = rooms.render(T, o.width, o.height);
    points += cloud_C.size();
    const int epoch_before = baseline_epoch.load();
    const auto start = Clock::now();
    mapper.insertKeyframe(static_cast<carve::mapping::KeyframeId>(scans), cloud_C, T);
    insert_s += secondsSince(start);
    const int epoch_after = baseline_epoch.load();
    const double wait_s = mapper.lockWaitStats().last_wait_s;
    if (epoch_before != epoch_after || (epoch_before & 1)) {
      max_wait_baseline_s = std::max(max_wait_baseline_s, wait_s);
    } else {
      max_wait_s = std::max(max_wait_s, wait_s);
    }
    scans_done = scans + 1;
    if ((scans + 1) % o.publish_every == 0) {
      std::lock_guard<std::mutex> lock(m);
      ++cycles_requested;
      cv.notify_all();
    }
  }
  {
    std::lock_guard<std::mutex> lock(m);
    done = true;
    ++cycles_requested;
    cv.notify_all();
  }
  publisher.join();
  if (reached.size() < checkpoints.size()) {
    throw carve::Error("the map reached " + std::to_string(known_voxels.load()) + " voxels in " +
                       std::to_string(scans) + " scans, short of " +
                       std::to_string(checkpoints.back()));
  }
  std::cerr << scans << " scans (" << points / std::max<std::size_t>(1, scans)
            << " points each), insert " << insert_s * 1e3 / scans << " ms/scan; longest insert "
            << "wait for the map lock: " << max_wait_s * 1e3 << " ms while the renderer published, "
            << max_wait_baseline_s * 1e3 << " ms during a full republish; publish cycles p50 "
            << percentile(cycle_cpu_s, 0.5) * 1e3 << " ms CPU (" << percentile(cycle_s, 0.5) * 1e3
            << " ms wall), p95 " << percentile(cycle_cpu_s, 0.95) * 1e3
            << " ms CPU, longest lock p95 " << percentile(cycle_lock_s, 0.95) * 1e3 << " ms\n";

  nlohmann::json j;
  j["mode"] = "publish";
  j["resolution"] = o.resolution_m;
  j["max_range"] = o.max_range_m;
  j["threads"] = o.threads;
  j["image"] = std::to_string(o.width) + "x" + std::to_string(o.height);
  j["publish_every_scans"] = o.publish_every;
  j["scans"] = scans;
  j["insert_ms_per_scan"] = insert_s * 1e3 / scans;
  j["max_insert_wait_ms"] = max_wait_s * 1e3;
  j["max_insert_wait_full_republish_ms"] = max_wait_baseline_s * 1e3;
  j["publish_cycles"] = cycle_s.size();
  j["publish_cycle_p50_ms"] = percentile(cycle_s, 0.5) * 1e3;
  j["publish_cycle_cpu_p50_ms"] = percentile(cycle_cpu_s, 0.5) * 1e3;
  j["publish_cycle_cpu_p95_ms"] = percentile(cycle_cpu_s, 0.95) * 1e3;
  j["publish_cycle_p95_ms"] = percentile(cycle_s, 0.95) * 1e3;
  j["publish_longest_lock_max_ms"] =
      cycle_lock_s.empty() ? 0.0
                           : *std::max_element(cycle_lock_s.begin(), cycle_lock_s.end()) * 1e3;
  for (const Checkpoint& c : reached) {
    nlohmann::json p;
    p["voxels"] = c.voxels;
    p["scans"] = c.scans;
    p["blocks"] = c.blocks;
    p["blocks_rendered"] = c.blocks_rendered;
    p["slices"] = c.slices;
    p["new_ms"] = c.new_s * 1e3;
    p["new_cpu_ms"] = c.new_cpu_s * 1e3;
    p["new_locked_ms"] = c.new_locked_s * 1e3;
    p["new_longest_lock_ms"] = c.new_longest_lock_s * 1e3;
    p["new_assemble_ms"] = c.new_assemble_s * 1e3;
    p["renderer_from_scratch_ms"] = c.scratch_s * 1e3;
    p["full_republish_ms"] = c.full.serverStyle() * 1e3;
    p["full_binary_ms"] = c.full.binary_s * 1e3;
    p["full_full_ms"] = c.full.full_s * 1e3;
    p["full_centers_ms"] = c.full.centers_s * 1e3;
    p["previous_publisher_ms"] = c.full.previousPublisher() * 1e3;
    p["previous_publisher_cpu_ms"] = c.full_cpu_s * 1e3;
    j["checkpoints"].push_back(p);
  }
  j["load_before"] = load_before;
  j["load_after"] = loadAverage();
  std::cout << j.dump() << std::endl;
  return 0;
}

// ---- --rebuild: the map rebuild after a loop closure ----------------------------------------

struct RebuildOptions {
  std::string dataset;
  int frames = 0;  // 0: every frame
  int frame_step = 1;
  // OctomapNodelet's defaults (config/octomap.yaml): 5 cm voxels, 5 m rays, 2 threads, every
  // second pixel, 2.5 cm store voxels, a 256 MB store.
  double resolution_m = 0.05;
  double max_range_m = 5.0;
  int threads = 2;
  int pixel_stride = 2;
  double store_mb = 256.0;
  // While the rebuild runs, the camera revisits the start: the first `during` frames come again
  // (new keyframes) at one per insert_period_s.
  int during = 50;
  double insert_period_s = 0.5;  // one keyframe every 0.5 s meanwhile (2 keyframes per second)
  // The correction a loop closure spreads along the trajectory: keyframe i of n moves by
  // i/(n-1) of it (a rotation about the world z axis and a translation).
  double perturb_deg = 1.0;
  double perturb_m = 0.05;
};

void rebuildUsage() {
  std::cerr << "usage: carve_bench_octomap --rebuild --dataset 7scenes:DIR [--frames 0 (all)]\n"
               "         [--frame-step 1] [--resolution 0.05] [--max-range 5] [--threads 2]\n"
               "         [--pixel-stride 2] [--store-mb 256] [--during 50] [--insert-period 0.5]\n"
               "         [--perturb-deg 1] [--perturb-m 0.05]\n";
}

RebuildOptions parseRebuild(int argc, char** argv) {
  RebuildOptions o;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw carve::Error("option " + arg + " needs a value");
      return argv[++i];
    };
    if (arg == "--rebuild") continue;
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
    else if (arg == "--store-mb")
      o.store_mb = std::stod(value());
    else if (arg == "--during")
      o.during = std::stoi(value());
    else if (arg == "--insert-period")
      o.insert_period_s = std::stod(value());
    else if (arg == "--perturb-deg")
      o.perturb_deg = std::stod(value());
    else if (arg == "--perturb-m")
      o.perturb_m = std::stod(value());
    else if (arg == "-h" || arg == "--help") {
      rebuildUsage();
      std::exit(0);
    } else {
      throw carve::Error("--rebuild: unknown option '" + arg + "'");
    }
  }
  if (o.dataset.empty()) throw carve::Error("--rebuild: --dataset is required (e.g. 7scenes:DIR)");
  if (o.frames < 0) throw carve::Error("--frames must be >= 0 (0 = all)");
  if (o.frame_step < 1) throw carve::Error("--frame-step must be >= 1");
  if (o.during < 0) throw carve::Error("--during must be >= 0");
  if (!(o.insert_period_s >= 0.0)) throw carve::Error("--insert-period must be >= 0 s");
  if (!(o.store_mb >= 0.0)) throw carve::Error("--store-mb must be >= 0 (0 = unbounded)");
  return o;
}

int runRebuildBench(int argc, char** argv) {
  using carve::mapping::KeyframeId;
  const RebuildOptions o = parseRebuild(argc, argv);
  const std::string load_before = loadAverage();
  auto dataset = carve::dataset::openDataset(o.dataset);
  std::vector<std::size_t> indices;
  for (std::size_t i = 0; i < dataset->size(); i += static_cast<std::size_t>(o.frame_step)) {
    if (o.frames > 0 && indices.size() >= static_cast<std::size_t>(o.frames)) break;
    indices.push_back(i);
  }
  if (indices.size() < 2) throw carve::Error("--rebuild needs at least 2 frames");
  const std::size_t during = std::min(indices.size(), static_cast<std::size_t>(o.during));
  const std::size_t before = indices.size();  // keyframes in the map at the loop
  std::cerr << "dataset " << dataset->description() << ": " << before
            << " keyframes before the loop, up to " << during
            << " (its first frames again) inserted during the rebuild\n";

  carve::mapping::OctomapMapper::Config config;
  config.integrator.resolution_m = o.resolution_m;
  config.integrator.max_range_m = o.max_range_m;
  config.integrator.num_threads = o.threads;
  config.store.max_bytes = static_cast<std::size_t>(o.store_mb * 1e6);
  carve::mapping::OctomapMapper mapper(config);

  // The map before the loop, keyframe by keyframe as the nodelet's worker inserts them.
  std::vector<Eigen::Isometry3d> poses;
  std::vector<Keyframe> revisit;  // the first `during` frames, inserted again during the rebuild
  std::size_t points = 0;
  double insert_s = 0.0, insert_max_s = 0.0, load_s = 0.0;
  for (std::size_t k = 0; k < before; ++k) {
    auto start = Clock::now();
    Keyframe f = loadCameraFrame(*dataset, indices[k], o.pixel_stride);
    load_s += secondsSince(start);
    points += f.cloud_C.size();
    start = Clock::now();
    mapper.insertKeyframe(static_cast<KeyframeId>(k), f.cloud_C, f.T_W_C);
    const double s = secondsSince(start);
    insert_s += s;
    insert_max_s = std::max(insert_max_s, s);
    poses.push_back(f.T_W_C);
    if (k < during) revisit.push_back(std::move(f));
  }
  mapper.takeChanges();
  const auto stats_before = mapper.stats();
  const auto store = mapper.storeStats();
  std::cerr << "inserted " << before << " keyframes (" << points / before
            << " points each): " << insert_s * 1e3 / before << " ms per insert, longest "
            << insert_max_s * 1e3 << " ms; loading " << load_s * 1e3 / before
            << " ms per frame; map " << stats_before.toString() << "; store " << store.store.entries
            << " keyframes, " << store.store.bytes / 1e6 << " MB, " << store.store.dropped
            << " dropped\n";

  // The loop closure: every keyframe re-posed, the correction growing along the trajectory.
  std::map<KeyframeId, Eigen::Isometry3d> moved;
  const Eigen::Vector3d shift = Eigen::Vector3d(1.0, -0.5, 0.2).normalized() * o.perturb_m;
  for (std::size_t k = 0; k < before; ++k) {
    const double f = before > 1 ? static_cast<double>(k) / (before - 1) : 1.0;
    const Eigen::Isometry3d correction(
        Eigen::Translation3d(f * shift) *
        Eigen::AngleAxisd(f * o.perturb_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()));
    moved[static_cast<KeyframeId>(k)] = correction * poses[k];
  }
  mapper.resetLockWaitStats();
  const auto rebuild_start = Clock::now();
  const std::size_t ignored = mapper.updatePoses(moved);
  const double update_s = secondsSince(rebuild_start);
  // Keyframes keep coming at the nodelet's pace while the map is rebuilt behind them.
  std::size_t inserted_during = 0;
  double during_insert_max_s = 0.0, during_insert_s = 0.0;
  while (inserted_during < revisit.size() && mapper.rebuildPending()) {
    const auto due = rebuild_start +
                     std::chrono::duration_cast<Clock::duration>(
                         std::chrono::duration<double>(o.insert_period_s * (inserted_during + 1)));
    // Polled, so the swap is seen within 2 ms (the rebuild's end is timed from here too).
    while (Clock::now() < due && mapper.rebuildPending())
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    if (!mapper.rebuildPending()) break;
    const Keyframe& f = revisit[inserted_during];
    const auto start = Clock::now();
    mapper.insertKeyframe(static_cast<KeyframeId>(before + inserted_during), f.cloud_C, f.T_W_C);
    const double s = secondsSince(start);
    during_insert_s += s;
    during_insert_max_s = std::max(during_insert_max_s, s);
    ++inserted_during;
  }
  mapper.waitForRebuild();
  const double rebuild_wall_s = secondsSince(rebuild_start);
  const auto waits = mapper.lockWaitStats();
  const double rebuild_s = mapper.lastRebuildSeconds();
  const carve::mapping::MapChanges changes = mapper.takeChanges();
  if (!changes.full) throw carve::Error("the rebuild's swap did not report a full change");
  if (mapper.rebuildsCompleted() != 1) {
    throw carve::Error("expected one rebuild, " + std::to_string(mapper.rebuildsCompleted()) +
                       " completed");
  }
  const auto stats_after = mapper.stats();
  const std::size_t reposed = moved.size() - ignored;
  std::cerr << "loop closure re-posing " << reposed << " keyframes (" << ignored
            << " ignored, dropped from the store): updatePoses " << update_s * 1e3
            << " ms, rebuild " << rebuild_s << " s (" << rebuild_s * 1e3 / reposed
            << " ms per keyframe), swapped " << rebuild_wall_s << " s after the correction; "
            << inserted_during << " keyframes inserted meanwhile, each "
            << during_insert_s * 1e3 / std::max<std::size_t>(1, inserted_during) << " ms, longest "
            << during_insert_max_s * 1e3 << " ms, longest wait for the map lock "
            << waits.max_wait_s * 1e3 << " ms; map after " << stats_after.toString()
            << "; load average before " << load_before << ", after " << loadAverage() << "\n";

  nlohmann::json j;
  j["mode"] = "rebuild";
  j["dataset"] = dataset->description();
  j["resolution"] = o.resolution_m;
  j["max_range"] = o.max_range_m;
  j["threads"] = o.threads;
  j["pixel_stride"] = o.pixel_stride;
  j["points_per_keyframe"] = points / before;
  j["keyframes_before"] = before;
  j["insert_ms"] = insert_s * 1e3 / before;
  j["insert_max_ms"] = insert_max_s * 1e3;
  j["store_keyframes"] = store.store.entries;
  j["store_mb"] = store.store.bytes / 1e6;
  j["store_dropped"] = store.store.dropped;
  j["known_voxels"] = stats_before.known_voxels;
  j["perturb_deg"] = o.perturb_deg;
  j["perturb_m"] = o.perturb_m;
  j["keyframes_reposed"] = reposed;
  j["ignored"] = ignored;
  j["update_poses_ms"] = update_s * 1e3;
  j["rebuild_s"] = rebuild_s;
  j["rebuild_ms_per_keyframe"] = rebuild_s * 1e3 / reposed;
  j["swap_after_s"] = rebuild_wall_s;
  j["inserted_during_rebuild"] = inserted_during;
  j["insert_period_s"] = o.insert_period_s;
  j["during_insert_ms"] = during_insert_s * 1e3 / std::max<std::size_t>(1, inserted_during);
  j["during_insert_max_ms"] = during_insert_max_s * 1e3;
  j["max_insert_lock_wait_ms"] = waits.max_wait_s * 1e3;
  j["known_voxels_after"] = stats_after.known_voxels;
  j["load_before"] = load_before;
  j["load_after"] = loadAverage();
  std::cout << j.dump() << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    for (int i = 1; i < argc; ++i) {
      if (std::string(argv[i]) == "--publish") return runPublishBench(argc, argv);
      if (std::string(argv[i]) == "--rebuild") return runRebuildBench(argc, argv);
    }
    return run(parse(argc, argv));
  } catch (const std::exception& e) {
    std::cerr << "carve_bench_octomap: " << e.what() << "\n";
    usage();
    return 2;
  }
}
