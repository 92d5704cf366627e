#include "carve_ros/core/mapping/octomap_integrator.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <thread>
#include <utility>

#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/mapping/map_serialization.h"
#include "internal/batch_tree_update.h"
#include "internal/flat_key_index.h"
#include "internal/ray_caster.h"
#include "internal/tree_dispatch.h"
#include "internal/voxel_bitmap.h"
#include "internal/voxel_code.h"

namespace carve::mapping {
namespace {

using internal::FlatKeyIndex;
using internal::RayCaster;

// Scans whose inner nodes are fixed together by integrateBatch (bounds the held updates).
constexpr std::size_t kScansPerInnerUpdate = 16;
// Largest "seen" bitmap per scan (16 MB); a scan reaching further uses hash sets only.
constexpr std::size_t kMaxBitmapBits = std::size_t{1} << 27;

struct KeyBox {
  int min[3] = {65536, 65536, 65536};
  int max[3] = {-1, -1, -1};
  void add(std::uint64_t packed) {
    const int k[3] = {static_cast<int>(packed & 0xffff), static_cast<int>((packed >> 16) & 0xffff),
                      static_cast<int>((packed >> 32) & 0xffff)};
    for (int i = 0; i < 3; ++i) {
      min[i] = std::min(min[i], k[i]);
      max[i] = std::max(max[i], k[i]);
    }
  }
  void add(const KeyBox& other) {
    for (int i = 0; i < 3; ++i) {
      min[i] = std::min(min[i], other.min[i]);
      max[i] = std::max(max[i], other.max[i]);
    }
  }
  bool empty() const { return max[0] < 0; }
};

// Sum of the points that fell in one voxel: rays are cast to their centroid, which lies inside
// the voxel (it is convex) and on the observed surface, unlike the voxel centre.
struct PointSum {
  double x = 0.0, y = 0.0, z = 0.0;
  std::uint32_t count = 0;
  void add(const octomap::point3d& p) {
    x += p.x();
    y += p.y();
    z += p.z();
    ++count;
  }
  void add(const PointSum& o) {
    x += o.x;
    y += o.y;
    z += o.z;
    count += o.count;
  }
};

// Per-thread scratch; kept between calls so the hash tables do not re-allocate every frame.
struct WorkerScratch {
  FlatKeyIndex occupied;  // packed keys of endpoint voxels in this thread's chunk
  std::vector<std::array<std::uint32_t, 4>> color_sums;  // r, g, b, count per occupied index
  FlatKeyIndex ray_cells;          // discretised: endpoint / max-range-end cells, one ray each
  std::vector<PointSum> ray_sums;  // per ray cell
  std::vector<octomap::point3d> targets;  // ray ends (not discretised)
  internal::FlatKeySet free;              // ray voxels outside the bitmap (or all, without one)
  std::vector<std::uint64_t> new_keys;    // ray voxels this thread set first in the bitmap
  std::vector<std::uint64_t> free_codes;
  KeyBox box;
  std::size_t points_used = 0;
};

// One scan's update, ready for the tree: sorted Morton codes, free and occupied disjoint.
struct ScanUpdate {
  std::vector<std::uint64_t> free_codes;
  std::vector<std::uint64_t> occupied_codes;
  std::vector<Rgb> occupied_colors;  // parallel to occupied_codes, colour mode only
  KeyBox box;
  IntegrationStats stats;
};

// What one scan in flight needs beyond its threads' scratch.
struct ScanContext {
  FlatKeyIndex occupied;
  std::vector<std::array<std::uint32_t, 4>> color_sums;
  FlatKeyIndex ray_cells;
  std::vector<PointSum> ray_sums;
  std::vector<octomap::point3d> targets;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> occupied_sorted;
  std::vector<std::uint64_t> merge_tmp;
  internal::VoxelBitmap seen;  // the scan's ray voxels, shared by its threads
};

template <typename Fn>
void parallelFor(int n, Fn&& fn) {
  if (n <= 1) {
    fn(0);
    return;
  }
  std::vector<std::thread> threads;
  threads.reserve(n - 1);
  for (int i = 1; i < n; ++i) threads.emplace_back([&fn, i] { fn(i); });
  fn(0);
  for (auto& t : threads) t.join();
}

// Sorted-unique merge of b into a.
void mergeUnique(std::vector<std::uint64_t>* a, const std::vector<std::uint64_t>& b,
                 std::vector<std::uint64_t>* tmp) {
  tmp->clear();
  tmp->reserve(a->size() + b.size());
  std::set_union(a->begin(), a->end(), b.begin(), b.end(), std::back_inserter(*tmp));
  a->swap(*tmp);
}

}  // namespace

IntegrationStats& IntegrationStats::operator+=(const IntegrationStats& other) {
  points_in += other.points_in;
  points_used += other.points_used;
  rays += other.rays;
  free_updates += other.free_updates;
  occupied_updates += other.occupied_updates;
  return *this;
}

std::string OctomapIntegrator::Config::validate() const {
  std::ostringstream error;
  auto probability = [&](const char* name, double value) {
    if (!(value > 0.0 && value < 1.0) && error.tellp() == 0) {
      error << name << " = " << value << ", expected a probability in (0, 1)";
    }
  };
  if (!(resolution_m > 0.0)) error << "resolution_m = " << resolution_m << ", expected > 0";
  probability("prob_hit", prob_hit);
  probability("prob_miss", prob_miss);
  probability("clamping_min", clamping_min);
  probability("clamping_max", clamping_max);
  probability("occupancy_threshold", occupancy_threshold);
  if (error.tellp() != 0) return error.str();
  if (prob_hit <= 0.5)
    error << "prob_hit = " << prob_hit << ", expected > 0.5 (a hit raises)";
  else if (prob_miss >= 0.5)
    error << "prob_miss = " << prob_miss << ", expected < 0.5";
  else if (clamping_min >= clamping_max) {
    error << "clamping_min = " << clamping_min << " must be below clamping_max = " << clamping_max;
  } else if (max_range_m == 0.0) {
    error << "max_range_m = 0, expected > 0 or < 0 (unlimited)";
  } else if (pointcloud_min_z_m > pointcloud_max_z_m) {
    error << "pointcloud_min_z_m = " << pointcloud_min_z_m
          << " exceeds pointcloud_max_z_m = " << pointcloud_max_z_m;
  } else if (ray_subdivision < 1 || ray_subdivision > 8) {
    error << "ray_subdivision = " << ray_subdivision << ", expected 1..8";
  } else if (num_threads < 1 || num_threads > 256) {
    error << "num_threads = " << num_threads << ", expected 1..256";
  }
  return error.str();
}

std::unique_ptr<octomap::AbstractOccupancyOcTree> makeTree(
    const OctomapIntegrator::Config& config) {
  std::unique_ptr<octomap::AbstractOccupancyOcTree> tree;
  if (config.color) {
    tree = std::make_unique<octomap::ColorOcTree>(config.resolution_m);
  } else {
    tree = std::make_unique<octomap::OcTree>(config.resolution_m);
  }
  tree->setProbHit(config.prob_hit);
  tree->setProbMiss(config.prob_miss);
  tree->setClampingThresMin(config.clamping_min);
  tree->setClampingThresMax(config.clamping_max);
  tree->setOccupancyThres(config.occupancy_threshold);
  return tree;
}

struct OctomapIntegrator::Workspace {
  explicit Workspace(const Config& config, int threads)
      : caster(config.resolution_m), workers(threads), contexts(threads) {}

  // Fills `update` from one scan using scratch workers[first .. first + count), in the four
  // steps below.
  void computeScan(const Config& config, const PointCloud& cloud, const Eigen::Vector3d& origin_W,
                   ScanContext& ctx, int first, int count, ScanUpdate* update);

  RayCaster caster;
  std::vector<WorkerScratch> workers;
  std::vector<ScanContext> contexts;
  std::vector<ScanUpdate> updates;
  std::vector<std::uint64_t> touched;
  std::vector<std::uint64_t> touched_scan;
  std::vector<std::uint64_t> merge_tmp;
  std::vector<std::uint64_t> changed_blocks;  // MapChanges::blocks of one applyUpdates call

 private:
  // 1. Classifies the points in parallel chunks (one per worker): hit voxels (with colour sums)
  // and ray ends (the cells' point sums when discretising).
  void classifyEndpoints(const Config& config, const PointCloud& cloud,
                         const octomap::point3d& origin, bool use_color, int first, int count);
  // 2. Merges the chunks into ctx: the distinct hit voxels and one ray target per cell (or per
  // point); counts points and rays into update->stats.
  void mergeEndpoints(const Config& config, bool use_color, std::size_t n, ScanContext& ctx,
                      int first, int count, ScanUpdate* update);
  // 3. Casts the rays in parallel chunks; each worker keeps the free voxels it found first that
  // were not hit, as sorted Morton codes.
  void castRaysToFreeVoxels(const octomap::point3d& origin, ScanContext& ctx, int first, int count);
  // 4. Merges the workers' free lists into update->free_codes and sorts the hits (with their
  // mean colours) into update->occupied_codes.
  void mergeFreeVoxelsAndSortHits(bool use_color, ScanContext& ctx, int first, int count,
                                  ScanUpdate* update);
};

void OctomapIntegrator::Workspace::computeScan(const Config& config, const PointCloud& cloud,
                                               const Eigen::Vector3d& origin_W, ScanContext& ctx,
                                               int first, int count, ScanUpdate* update) {
  const octomap::point3d origin(static_cast<float>(origin_W.x()), static_cast<float>(origin_W.y()),
                                static_cast<float>(origin_W.z()));
  const bool use_color = config.color && cloud.hasColors();
  classifyEndpoints(config, cloud, origin, use_color, first, count);
  mergeEndpoints(config, use_color, cloud.size(), ctx, first, count, update);
  castRaysToFreeVoxels(origin, ctx, first, count);
  mergeFreeVoxelsAndSortHits(use_color, ctx, first, count, update);
}

void OctomapIntegrator::Workspace::classifyEndpoints(const Config& config, const PointCloud& cloud,
                                                     const octomap::point3d& origin, bool use_color,
                                                     int first, int count) {
  const bool use_confidence = cloud.hasConfidence();
  const double max_range = config.max_range_m;
  const std::size_t n = cloud.size();
  // Cell of a ray end: the voxel split `ray_subdivision` times per axis; `kind` keeps hit
  // cells apart from max-range-end cells.
  const double cell_factor = config.ray_subdivision / config.resolution_m;
  const std::int64_t cell_offset =
      static_cast<std::int64_t>(RayCaster::kTreeMaxVal) * config.ray_subdivision;
  auto rayCell = [&](const octomap::point3d& p, std::uint64_t kind) {
    std::uint64_t code = kind << 63;
    for (int a = 0; a < 3; ++a) {
      const std::int64_t c =
          static_cast<std::int64_t>(std::floor(cell_factor * p(a))) + cell_offset;
      code |= (static_cast<std::uint64_t>(c) & 0x1fffff) << (21 * a);
    }
    return code;
  };

  // 1. Classify points: endpoint voxels (hits) and ray ends, in parallel chunks.
  parallelFor(count, [&](int t) {
    WorkerScratch& w = workers[first + t];
    w.occupied.clear();
    w.color_sums.clear();
    w.ray_cells.clear();
    w.ray_sums.clear();
    w.targets.clear();
    w.points_used = 0;
    const std::size_t begin = n * t / count;
    const std::size_t end = n * (t + 1) / count;
    for (std::size_t i = begin; i < end; ++i) {
      const Eigen::Vector3f& q = cloud.points[i];
      if (!std::isfinite(q.x()) || !std::isfinite(q.y()) || !std::isfinite(q.z())) continue;
      if (use_confidence && !(cloud.confidence[i] >= config.min_confidence)) continue;
      if (q.z() < config.pointcloud_min_z_m || q.z() > config.pointcloud_max_z_m) continue;
      ++w.points_used;
      const octomap::point3d p(q.x(), q.y(), q.z());
      if (max_range < 0.0 || (p - origin).norm() <= max_range) {
        octomap::OcTreeKey key;
        if (caster.coordToKeyChecked(p, &key)) {
          bool inserted = false;
          const std::uint32_t index = w.occupied.insert(internal::packKey(key), &inserted);
          if (config.discretize) {
            const std::uint32_t cell = w.ray_cells.insert(rayCell(p, 0), &inserted);
            if (inserted) w.ray_sums.emplace_back();
            w.ray_sums[cell].add(p);
          }
          if (use_color) {
            if (inserted) w.color_sums.push_back({0, 0, 0, 0});
            auto& sum = w.color_sums[index];
            sum[0] += cloud.colors[i][0];
            sum[1] += cloud.colors[i][1];
            sum[2] += cloud.colors[i][2];
            sum[3] += 1;
          }
        }
        if (!config.discretize) w.targets.push_back(p);
      } else {
        const octomap::point3d new_end =
            origin + (p - origin).normalized() * static_cast<float>(max_range);
        if (config.discretize) {
          octomap::OcTreeKey key;
          if (caster.coordToKeyChecked(new_end, &key)) {
            bool inserted = false;
            const std::uint32_t cell = w.ray_cells.insert(rayCell(new_end, 1), &inserted);
            if (inserted) w.ray_sums.emplace_back();
            w.ray_sums[cell].add(new_end);
          }
        } else {
          w.targets.push_back(new_end);
        }
      }
    }
  });
}

void OctomapIntegrator::Workspace::mergeEndpoints(const Config& config, bool use_color,
                                                  std::size_t n, ScanContext& ctx, int first,
                                                  int count, ScanUpdate* update) {
  // 2. Merge the chunks: distinct hit voxels (with colour sums) and the ray targets.
  ctx.occupied.clear();
  ctx.color_sums.clear();
  ctx.ray_cells.clear();
  ctx.ray_sums.clear();
  ctx.targets.clear();
  update->stats = IntegrationStats{};
  update->stats.points_in = n;
  for (int t = 0; t < count; ++t) {
    WorkerScratch& w = workers[first + t];
    update->stats.points_used += w.points_used;
    const auto& keys = w.occupied.keys();
    for (std::size_t j = 0; j < keys.size(); ++j) {
      bool inserted = false;
      const std::uint32_t index = ctx.occupied.insert(keys[j], &inserted);
      if (use_color) {
        if (inserted) ctx.color_sums.push_back({0, 0, 0, 0});
        for (int c = 0; c < 4; ++c) ctx.color_sums[index][c] += w.color_sums[j][c];
      }
    }
    if (!config.discretize)
      ctx.targets.insert(ctx.targets.end(), w.targets.begin(), w.targets.end());
  }
  if (config.discretize) {
    for (int t = 0; t < count; ++t) {
      const WorkerScratch& w = workers[first + t];
      const auto& cells = w.ray_cells.keys();
      for (std::size_t j = 0; j < cells.size(); ++j) {
        bool inserted = false;
        const std::uint32_t index = ctx.ray_cells.insert(cells[j], &inserted);
        if (inserted) ctx.ray_sums.emplace_back();
        ctx.ray_sums[index].add(w.ray_sums[j]);
      }
    }
    // One ray per cell, to the centroid of its points: inside the cell (it is convex), so the
    // ray ends in the hit voxel, and on the observed surface.
    ctx.targets.reserve(ctx.ray_sums.size());
    for (const PointSum& sum : ctx.ray_sums) {
      ctx.targets.emplace_back(static_cast<float>(sum.x / sum.count),
                               static_cast<float>(sum.y / sum.count),
                               static_cast<float>(sum.z / sum.count));
    }
  }
  update->stats.rays = ctx.targets.size();
}

void OctomapIntegrator::Workspace::castRaysToFreeVoxels(const octomap::point3d& origin,
                                                        ScanContext& ctx, int first, int count) {
  // 3. Cast the rays in parallel chunks; each thread keeps its distinct free voxels that were
  // not hit, as sorted Morton codes.
  const std::size_t num_targets = ctx.targets.size();
  // The box of the sensor and all ray ends (one voxel of margin) bounds every ray voxel.
  bool use_bitmap = false;
  {
    octomap::point3d lo = origin, hi = origin;
    for (const auto& p : ctx.targets) {
      for (unsigned a = 0; a < 3; ++a) {
        lo(a) = std::min(lo(a), p(a));
        hi(a) = std::max(hi(a), p(a));
      }
    }
    octomap::OcTreeKey klo, khi;
    if (caster.coordToKeyChecked(lo, &klo) && caster.coordToKeyChecked(hi, &khi)) {
      const int lo_key[3] = {klo[0] - 1, klo[1] - 1, klo[2] - 1};
      const int hi_key[3] = {khi[0] + 1, khi[1] + 1, khi[2] + 1};
      use_bitmap = ctx.seen.reset(lo_key, hi_key, kMaxBitmapBits);
    }
  }
  parallelFor(count, [&](int t) {
    WorkerScratch& w = workers[first + t];
    w.free.clear();
    w.new_keys.clear();
    w.free_codes.clear();
    w.box = KeyBox{};
    const std::size_t begin = num_targets * t / count;
    const std::size_t end = num_targets * (t + 1) / count;
    internal::FlatKeySet& free = w.free;
    if (use_bitmap) {
      internal::VoxelBitmap& seen = ctx.seen;
      std::vector<std::uint64_t>& new_keys = w.new_keys;
      for (std::size_t i = begin; i < end; ++i) {
        caster.castRay(origin, ctx.targets[i], [&](const octomap::OcTreeKey& key) {
          switch (seen.testAndSet(key)) {
            case internal::VoxelBitmap::Result::kNew:
              new_keys.push_back(internal::packKey(key));
              break;
            case internal::VoxelBitmap::Result::kOutside:
              free.insert(internal::packKey(key));
              break;
            case internal::VoxelBitmap::Result::kSeen:
              break;
          }
        });
      }
    } else {
      for (std::size_t i = begin; i < end; ++i) {
        caster.castRay(origin, ctx.targets[i], [&free](const octomap::OcTreeKey& key) {
          free.insert(internal::packKey(key));
        });
      }
    }
    w.free_codes.reserve(w.new_keys.size() + free.size());
    for (const std::vector<std::uint64_t>* keys : {&std::as_const(w.new_keys), &free.keys()}) {
      for (std::uint64_t key : *keys) {
        if (ctx.occupied.contains(key)) continue;
        w.free_codes.push_back(internal::packedToMorton(key));
        w.box.add(key);
      }
    }
    std::sort(w.free_codes.begin(), w.free_codes.end());
  });
}

void OctomapIntegrator::Workspace::mergeFreeVoxelsAndSortHits(bool use_color, ScanContext& ctx,
                                                              int first, int count,
                                                              ScanUpdate* update) {
  // 4. Merge the threads' free lists, and sort the hits.
  update->box = KeyBox{};
  update->free_codes.swap(workers[first].free_codes);
  update->box.add(workers[first].box);
  for (int t = 1; t < count; ++t) {
    mergeUnique(&update->free_codes, workers[first + t].free_codes, &ctx.merge_tmp);
    update->box.add(workers[first + t].box);
  }
  ctx.occupied_sorted.clear();
  const auto& hit_keys = ctx.occupied.keys();
  for (std::uint32_t j = 0; j < hit_keys.size(); ++j) {
    ctx.occupied_sorted.emplace_back(internal::packedToMorton(hit_keys[j]), j);
    update->box.add(hit_keys[j]);
  }
  std::sort(ctx.occupied_sorted.begin(), ctx.occupied_sorted.end());
  update->occupied_codes.clear();
  update->occupied_colors.clear();
  for (const auto& [code, j] : ctx.occupied_sorted) {
    update->occupied_codes.push_back(code);
    if (use_color) {
      const auto& sum = ctx.color_sums[j];
      update->occupied_colors.push_back({static_cast<std::uint8_t>(sum[0] / sum[3]),
                                         static_cast<std::uint8_t>(sum[1] / sum[3]),
                                         static_cast<std::uint8_t>(sum[2] / sum[3])});
    }
  }
  update->stats.free_updates = update->free_codes.size();
  update->stats.occupied_updates = update->occupied_codes.size();
}

OctomapIntegrator::OctomapIntegrator(const Config& config)
    : config_(config), changes_(config.resolution_m) {
  const std::string error = config_.validate();
  if (!error.empty()) throw Error("OctomapIntegrator config: " + error);
  tree_ = makeTree(config_);
  workspace_ = std::make_unique<Workspace>(config_, config_.num_threads);
}

OctomapIntegrator::~OctomapIntegrator() = default;

const octomap::OcTree* OctomapIntegrator::ocTree() const {
  return dynamic_cast<const octomap::OcTree*>(tree_.get());
}

const octomap::ColorOcTree* OctomapIntegrator::colorOcTree() const {
  return dynamic_cast<const octomap::ColorOcTree*>(tree_.get());
}

IntegrationStats OctomapIntegrator::integrate(const PointCloud& points_W,
                                              const Eigen::Vector3d& sensor_origin_W) {
  const std::string error = points_W.validate();
  if (!error.empty()) throw Error("OctomapIntegrator::integrate: " + error);
  Workspace& ws = *workspace_;
  ws.updates.resize(std::max<std::size_t>(ws.updates.size(), 1));
  ws.computeScan(config_, points_W, sensor_origin_W, ws.contexts[0], 0, config_.num_threads,
                 &ws.updates[0]);
  ws.touched.clear();
  applyUpdates(0, 1);
  return ws.updates[0].stats;
}

IntegrationStats OctomapIntegrator::integrateBatch(const std::vector<Scan>& scans) {
  for (std::size_t i = 0; i < scans.size(); ++i) {
    const std::string error = scans[i].points_W.validate();
    if (!error.empty()) {
      throw Error("OctomapIntegrator::integrateBatch: scan " + std::to_string(i) + ": " + error);
    }
  }
  Workspace& ws = *workspace_;
  IntegrationStats total;
  const int threads = config_.num_threads;
  const std::size_t group = std::min<std::size_t>(kScansPerInnerUpdate, scans.size());
  ws.updates.resize(std::max(ws.updates.size(), group));
  ws.touched.clear();
  for (std::size_t start = 0; start < scans.size(); start += group) {
    const std::size_t n = std::min(group, scans.size() - start);
    if (threads == 1 || n == 1) {
      for (std::size_t i = 0; i < n; ++i) {
        ws.computeScan(config_, scans[start + i].points_W, scans[start + i].sensor_origin_W,
                       ws.contexts[0], 0, threads, &ws.updates[i]);
      }
    } else {
      // Whole scans per thread: no merging across threads needed.
      const int workers = static_cast<int>(std::min<std::size_t>(threads, n));
      parallelFor(workers, [&](int w) {
        for (std::size_t i = w; i < n; i += workers) {
          ws.computeScan(config_, scans[start + i].points_W, scans[start + i].sensor_origin_W,
                         ws.contexts[w], w, 1, &ws.updates[i]);
        }
      });
    }
    applyUpdates(0, n);
    for (std::size_t i = 0; i < n; ++i) total += ws.updates[i].stats;
  }
  return total;
}

void OctomapIntegrator::applyUpdates(std::size_t first, std::size_t count) {
  Workspace& ws = *workspace_;
  const float hit = tree_->getProbHitLog();
  const float miss = tree_->getProbMissLog();
  internal::visitTree(*tree_, [&](auto& tree) {
    using TreeT = std::remove_reference_t<decltype(tree)>;
    using Node = typename TreeT::NodeType;
    internal::BatchTreeUpdate<Node> batch(&tree);
    ws.changed_blocks.clear();
    batch.recordChanges(&ws.changed_blocks, MapChanges::kBlockShift);
    ws.touched.clear();
    for (std::size_t i = first; i < first + count; ++i) {
      const ScanUpdate& u = ws.updates[i];
      if (config_.lazy_eval) {
        batch.apply(u.free_codes.data(), u.free_codes.size(), miss);
        batch.apply(u.occupied_codes.data(), u.occupied_codes.size(), hit,
                    u.occupied_colors.empty() ? nullptr : u.occupied_colors.data());
        ws.touched_scan.clear();
        std::merge(u.free_codes.begin(), u.free_codes.end(), u.occupied_codes.begin(),
                   u.occupied_codes.end(), std::back_inserter(ws.touched_scan));
        if (ws.touched.empty()) {
          ws.touched.swap(ws.touched_scan);
        } else {
          mergeUnique(&ws.touched, ws.touched_scan, &ws.merge_tmp);
        }
      } else {
        // octomap's own updates (pruning as they go): every touched block counts as changed.
        for (const std::vector<std::uint64_t>* codes : {&u.free_codes, &u.occupied_codes}) {
          for (std::uint64_t code : *codes) {
            const std::uint64_t block = code >> MapChanges::kBlockShift;
            if (ws.changed_blocks.empty() || ws.changed_blocks.back() != block)
              ws.changed_blocks.push_back(block);
          }
        }
        for (std::uint64_t code : u.free_codes) {
          tree.updateNode(internal::mortonToKey(code), miss, false);
        }
        for (std::size_t j = 0; j < u.occupied_codes.size(); ++j) {
          const octomap::OcTreeKey key = internal::mortonToKey(u.occupied_codes[j]);
          tree.updateNode(key, hit, false);
          if constexpr (std::is_same_v<Node, octomap::ColorOcTreeNode>) {
            if (!u.occupied_colors.empty()) {
              const Rgb& c = u.occupied_colors[j];
              tree.averageNodeColor(key, c[0], c[1], c[2]);
            }
          }
        }
      }
      if (!u.box.empty()) {
        changes_.addKeyBox(octomap::OcTreeKey(u.box.min[0], u.box.min[1], u.box.min[2]),
                           octomap::OcTreeKey(u.box.max[0], u.box.max[1], u.box.max[2]),
                           u.free_codes.size() + u.occupied_codes.size());
      }
    }
    if (config_.lazy_eval) batch.updateInner(ws.touched.data(), ws.touched.size());
    changes_.addBlocks(ws.changed_blocks.data(), ws.changed_blocks.size());
  });
}

void OctomapIntegrator::reset() {
  tree_->clear();
  changes_.markAll();
}

void OctomapIntegrator::prune() {
  tree_->prune();
  changes_.markRestructured();
}

void OctomapIntegrator::clearBoundingBox(const Eigen::Vector3d& min_W,
                                         const Eigen::Vector3d& max_W) {
  if (!(min_W.array() <= max_W.array()).all()) {
    std::ostringstream error;
    error << "clearBoundingBox: min (" << min_W.transpose() << ") must not exceed max ("
          << max_W.transpose() << ")";
    throw Error(error.str());
  }
  const octomap::point3d lo(min_W.x(), min_W.y(), min_W.z());
  const octomap::point3d hi(max_W.x(), max_W.y(), max_W.z());
  std::vector<std::uint64_t>& blocks = workspace_->changed_blocks;
  blocks.clear();
  internal::visitTree(*tree_, [&](auto& tree) {
    const float free_log_odds = tree.getClampingThresMinLog();
    for (auto it = tree.begin_leafs_bbx(lo, hi), end = tree.end_leafs_bbx(); it != end; ++it) {
      if (it->getLogOdds() == free_log_odds) continue;
      it->setLogOdds(free_log_odds);
      const std::uint64_t block =
          internal::packedToMorton(internal::packKey(it.getIndexKey())) >> MapChanges::kBlockShift;
      if (blocks.empty() || blocks.back() != block) blocks.push_back(block);
    }
    tree.updateInnerOccupancy();
  });
  changes_.addBlocks(blocks.data(), blocks.size());
  changes_.addMetricBox(min_W, max_W);
}

void OctomapIntegrator::save(const std::string& path) const { saveMap(*tree_, path); }

MapStats OctomapIntegrator::stats() const { return computeMapStats(*tree_); }

}  // namespace carve::mapping
