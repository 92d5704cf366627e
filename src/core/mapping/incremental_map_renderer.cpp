#include "carve_ros/core/mapping/incremental_map_renderer.h"

#include <algorithm>
#include <array>
#include <bitset>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <ostream>
#include <set>
#include <sstream>
#include <streambuf>
#include <type_traits>
#include <utility>
#include <vector>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/mapping/octomap_mapper.h"
#include "internal/tree_dispatch.h"
#include "internal/voxel_code.h"

namespace carve::mapping {
namespace {

using Clock = std::chrono::steady_clock;

constexpr unsigned kTreeDepth = 16;
constexpr unsigned kBlockDepth = MapChanges::kBlockDepth;
constexpr int kBlockSide = 1 << (kTreeDepth - kBlockDepth);  // voxels per block edge
constexpr int kBlockColumns = kBlockSide * kBlockSide;
constexpr int kBlockLevels = kTreeDepth - kBlockDepth + 1;  // leaf depths inside a block
constexpr int kBlockSlots = (1 << kBlockLevels) - 1;        // (depth, z cell) pairs in a block
constexpr int kLayers = 1 << 16;                            // z keys

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// An std::ostream that appends to a string (node->writeData writes through an ostream).
class StringSink : public std::streambuf {
 public:
  explicit StringSink(std::string* out) : out_(out) {}
  void setTarget(std::string* out) { out_ = out; }

 protected:
  int_type overflow(int_type c) override {
    if (c != traits_type::eof()) out_->push_back(static_cast<char>(c));
    return c;
  }
  std::streamsize xsputn(const char* s, std::streamsize n) override {
    out_->append(s, static_cast<std::size_t>(n));
    return n;
  }

 private:
  std::string* out_;
};

// Voxel counts of a set of leaves (MapStats' counting).
struct Counts {
  std::int64_t leaves = 0, known = 0, occupied = 0;
  void add(const Counts& o, int sign) {
    leaves += sign * o.leaves;
    known += sign * o.known;
    occupied += sign * o.occupied;
  }
};

// Leaves of one (depth, z cell) of a block: the same z extent, so the projection's height band
// takes all or none of them. Masks over the block's 16 x 16 columns (x + 16 y).
struct Slot {
  bool used = false;
  double z = 0.0, half = 0.0;  // as paintLeaves sees them: it.getZ(), 0.5 * it.getSize()
  std::bitset<kBlockColumns> occupied, free;
  bool operator==(const Slot& o) const {
    return used == o.used && z == o.z && half == o.half && occupied == o.occupied && free == o.free;
  }
};

// The cached rendering of one block (a depth-12 node and its subtree).
struct Block {
  int key0[3] = {0, 0, 0};  // index key of the block's corner
  std::string binary;       // writeBinaryNode(root) when the root has children, else empty
  std::string full;         // writeNodesRecurs(root)
  std::array<std::vector<Eigen::Vector3f>, kBlockLevels> centers;  // occupied, by depth - 12
  std::array<std::vector<Rgb>, kBlockLevels> colors;               // ColorOcTree only
  std::array<std::int64_t, kBlockSide> layer_area{};  // occupied finest cells per z layer
  std::array<Slot, kBlockSlots> slots;
  int min_x = 0, max_x = -1, min_y = 0, max_y = -1;  // key extent of its leaves
  Counts counts;

  bool sameProjection(const Block& o) const {
    return slots == o.slots && min_x == o.min_x && max_x == o.max_x && min_y == o.min_y &&
           max_y == o.max_y;
  }
  bool sameOccupied(const Block& o) const { return centers == o.centers && colors == o.colors; }
};

// A leaf above the block depth (a pruned node bigger than a block).
struct BigLeaf {
  int key[3] = {0, 0, 0};  // index key
  unsigned depth = 0;
  bool occupied = false;
  double x = 0.0, y = 0.0, z = 0.0, half = 0.0;  // centre, half the edge
  Rgb color{{0, 0, 0}};
  bool operator==(const BigLeaf& o) const {
    return key[0] == o.key[0] && key[1] == o.key[1] && key[2] == o.key[2] && depth == o.depth &&
           occupied == o.occupied && x == o.x && y == o.y && z == o.z && half == o.half &&
           color == o.color;
  }
};

// The nodes above the blocks, rendered on every update: their serialisation with the places
// where the blocks' go, the big leaves, and the blocks that exist (in the tree's order).
struct Skeleton {
  std::string binary, full;
  std::vector<std::pair<std::size_t, std::uint64_t>> binary_inserts, full_inserts;
  std::vector<BigLeaf> leaves;
  std::vector<std::pair<std::uint64_t, const void*>> block_roots;  // ascending block code
  std::size_t tree_size = 0;
  std::size_t node_bytes = 0, inner_node_bytes = 0, tree_bytes = 0;  // memoryUsage's terms

  void clear() {
    binary.clear();
    full.clear();
    binary_inserts.clear();
    full_inserts.clear();
    leaves.clear();
    block_roots.clear();
  }
};

std::uint64_t blockCode(const int key[3]) {
  const octomap::OcTreeKey k(static_cast<octomap::key_type>(key[0]),
                             static_cast<octomap::key_type>(key[1]),
                             static_cast<octomap::key_type>(key[2]));
  return internal::packedToMorton(internal::packKey(k)) >> MapChanges::kBlockShift;
}

template <typename TreeT>
Rgb nodeColor(const typename TreeT::NodeType* node) {
  if constexpr (std::is_same_v<TreeT, octomap::ColorOcTree>) {
    const auto c = node->getColor();
    return {c.r, c.g, c.b};
  } else {
    (void)node;
    return {0, 0, 0};
  }
}

// writeBinaryNode's two bytes: 2 bits per child (00 unknown, 01 free, 10 occupied, 11 inner,
// low bit first), children 0-3 then 4-7.
template <typename TreeT>
void appendBinaryCodes(const TreeT& t, const typename TreeT::NodeType* node, std::string* out) {
  unsigned char bytes[2] = {0, 0};
  for (unsigned i = 0; i < 8; ++i) {
    if (!t.nodeChildExists(node, i)) continue;
    const auto* child = t.getNodeChild(node, i);
    unsigned code;
    if (t.nodeHasChildren(child))
      code = 3;
    else if (t.isNodeOccupied(child))
      code = 2;
    else
      code = 1;
    bytes[i / 4] |= static_cast<unsigned char>(code << (2 * (i % 4)));
  }
  out->push_back(static_cast<char>(bytes[0]));
  out->push_back(static_cast<char>(bytes[1]));
}

// writeNodesRecurs' record of one node: its data (node->writeData), then one bit per child.
template <typename TreeT>
void appendNodeData(const typename TreeT::NodeType* node, const TreeT& t, std::string* out,
                    std::ostream& stream) {
  if constexpr (std::is_same_v<TreeT, octomap::OcTree>) {
    const float value = node->getValue();  // what OcTreeDataNode<float>::writeData writes
    out->append(reinterpret_cast<const char*>(&value), sizeof(value));
  } else {
    node->writeData(stream);  // writes to *out
  }
  char children = 0;
  for (unsigned i = 0; i < 8; ++i) {
    if (t.nodeChildExists(node, i)) children = static_cast<char>(children | (1 << i));
  }
  out->push_back(children);
}

void childKey(const int key[3], unsigned depth, unsigned i, int out[3]) {
  const int half = 1 << (kTreeDepth - depth - 1);
  out[0] = key[0] + ((i & 1) ? half : 0);
  out[1] = key[1] + ((i & 2) ? half : 0);
  out[2] = key[2] + ((i & 4) ? half : 0);
}

}  // namespace

struct IncrementalMapRenderer::State {
  explicit State(const Config& c) : config(c), sink(nullptr), stream(&sink) {
    layer_area.assign(kLayers, 0);
  }

  const Config& config;
  StringSink sink;
  std::ostream stream;

  // Pending work.
  bool all_dirty = true;
  std::set<std::uint64_t> dirty;
  bool committed = false;  // a consistent rendering exists
  double resolution_m = 0.0;
  std::string tree_type;

  // The cache.
  std::map<std::uint64_t, Block> blocks;
  Skeleton skeleton, scratch;            // committed / being walked
  std::vector<std::int64_t> layer_area;  // blocks' occupied area per z key
  Counts block_counts;

  // What changed since the last assembly.
  bool binary_dirty = true, full_dirty = true, occupied_dirty = true, grid_dirty = true,
       ground_dirty = true;

  void noteChanges(const MapChanges& changes) {
    if (changes.full || changes.restructured) {
      all_dirty = true;
      dirty.clear();
      return;
    }
    if (!all_dirty) dirty.insert(changes.blocks.begin(), changes.blocks.end());
  }

  bool pending() const { return all_dirty || !dirty.empty() || !committed; }

  void writeTo(std::string* out) {
    sink.setTarget(out);
    stream.clear();
  }

  template <typename TreeT>
  void walkSkeleton(const TreeT& t, const typename TreeT::NodeType* node, unsigned depth,
                    const int key[3]) {
    Skeleton& sk = scratch;
    writeTo(&sk.full);
    appendNodeData(node, t, &sk.full, stream);
    const bool has_children = t.nodeHasChildren(node);
    if (!has_children) {
      BigLeaf leaf;
      std::copy(key, key + 3, leaf.key);
      leaf.depth = depth;
      leaf.occupied = t.isNodeOccupied(node);
      leaf.x = t.keyToCoord(static_cast<octomap::key_type>(key[0]), depth);
      leaf.y = t.keyToCoord(static_cast<octomap::key_type>(key[1]), depth);
      leaf.z = t.keyToCoord(static_cast<octomap::key_type>(key[2]), depth);
      leaf.half = 0.5 * t.getNodeSize(depth);
      leaf.color = nodeColor<TreeT>(node);
      sk.leaves.push_back(leaf);
    }
    // writeBinaryData writes the root's codes even when it has no children.
    if (has_children || depth == 0) appendBinaryCodes(t, node, &sk.binary);
    if (!has_children) return;
    for (unsigned i = 0; i < 8; ++i) {
      if (!t.nodeChildExists(node, i)) continue;
      const auto* child = t.getNodeChild(node, i);
      int key_c[3];
      childKey(key, depth, i, key_c);
      if (depth + 1 == kBlockDepth) {
        const std::uint64_t code = blockCode(key_c);
        sk.full_inserts.emplace_back(sk.full.size(), code);
        if (t.nodeHasChildren(child)) sk.binary_inserts.emplace_back(sk.binary.size(), code);
        sk.block_roots.emplace_back(code, child);
      } else {
        walkSkeleton(t, child, depth + 1, key_c);
      }
    }
  }

  template <typename TreeT>
  void renderNode(const TreeT& t, const typename TreeT::NodeType* node, unsigned depth,
                  const int key[3], Block* b) {
    writeTo(&b->full);
    appendNodeData(node, t, &b->full, stream);
    if (t.nodeHasChildren(node)) {
      appendBinaryCodes(t, node, &b->binary);
      for (unsigned i = 0; i < 8; ++i) {
        if (!t.nodeChildExists(node, i)) continue;
        int key_c[3];
        childKey(key, depth, i, key_c);
        renderNode(t, t.getNodeChild(node, i), depth + 1, key_c, b);
      }
      return;
    }
    // A leaf.
    const int span = 1 << (kTreeDepth - depth);
    const std::int64_t voxels = std::int64_t{1} << (3 * (kTreeDepth - depth));
    const bool occupied = t.isNodeOccupied(node);
    ++b->counts.leaves;
    b->counts.known += voxels;
    if (occupied) {
      b->counts.occupied += voxels;
      for (int z = key[2]; z < key[2] + span; ++z)
        b->layer_area[z - b->key0[2]] += static_cast<std::int64_t>(span) * span;
      const double z = t.keyToCoord(static_cast<octomap::key_type>(key[2]), depth);
      if (z > config.occupied.min_z_m && z < config.occupied.max_z_m) {
        const unsigned level = depth - kBlockDepth;
        b->centers[level].emplace_back(t.keyToCoord(static_cast<octomap::key_type>(key[0]), depth),
                                       t.keyToCoord(static_cast<octomap::key_type>(key[1]), depth),
                                       z);
        if constexpr (std::is_same_v<TreeT, octomap::ColorOcTree>) {
          b->colors[level].push_back(nodeColor<TreeT>(node));
        }
      }
    }
    Slot& slot = b->slots[((1 << (depth - kBlockDepth)) - 1) +
                          ((key[2] - b->key0[2]) >> (kTreeDepth - depth))];
    if (!slot.used) {
      slot.used = true;
      slot.z = t.keyToCoord(static_cast<octomap::key_type>(key[2]), depth);
      slot.half = 0.5 * t.getNodeSize(depth);
    }
    auto& mask = occupied ? slot.occupied : slot.free;
    const int x0 = key[0] - b->key0[0], y0 = key[1] - b->key0[1];
    for (int y = y0; y < y0 + span; ++y)
      for (int x = x0; x < x0 + span; ++x) mask.set(static_cast<std::size_t>(x + kBlockSide * y));
    if (b->max_x < b->min_x) {
      b->min_x = key[0];
      b->max_x = key[0] + span - 1;
      b->min_y = key[1];
      b->max_y = key[1] + span - 1;
    } else {
      b->min_x = std::min(b->min_x, key[0]);
      b->max_x = std::max(b->max_x, key[0] + span - 1);
      b->min_y = std::min(b->min_y, key[1]);
      b->max_y = std::max(b->max_y, key[1] + span - 1);
    }
  }

  void addBlockTotals(const Block& b, int sign) {
    block_counts.add(b.counts, sign);
    for (int z = 0; z < kBlockSide; ++z) layer_area[b.key0[2] + z] += sign * b.layer_area[z];
  }

  void dropBlock(std::map<std::uint64_t, Block>::iterator it) {
    const Block& b = it->second;
    addBlockTotals(b, -1);
    binary_dirty = full_dirty = grid_dirty = true;
    if (!b.binary.empty()) binary_dirty = true;
    for (const auto& c : b.centers) occupied_dirty = occupied_dirty || !c.empty();
    for (const auto a : b.layer_area) ground_dirty = ground_dirty || a != 0;
    blocks.erase(it);
  }

  template <typename TreeT>
  void renderBlock(const TreeT& t, std::uint64_t code, const typename TreeT::NodeType* root) {
    Block fresh;
    const octomap::OcTreeKey k = internal::mortonToKey(code << MapChanges::kBlockShift);
    for (int a = 0; a < 3; ++a) fresh.key0[a] = k[a];
    renderNode(t, root, kBlockDepth, fresh.key0, &fresh);
    auto it = blocks.find(code);
    if (it == blocks.end()) {
      binary_dirty = full_dirty = grid_dirty = true;
      for (const auto& c : fresh.centers) occupied_dirty = occupied_dirty || !c.empty();
      ground_dirty = ground_dirty || fresh.counts.occupied > 0;
      addBlockTotals(fresh, 1);
      blocks.emplace(code, std::move(fresh));
      return;
    }
    Block& old = it->second;
    binary_dirty = binary_dirty || old.binary != fresh.binary;
    full_dirty = full_dirty || old.full != fresh.full;
    occupied_dirty = occupied_dirty || !old.sameOccupied(fresh);
    grid_dirty = grid_dirty || !old.sameProjection(fresh);
    ground_dirty = ground_dirty || old.layer_area != fresh.layer_area;
    addBlockTotals(old, -1);
    addBlockTotals(fresh, 1);
    old = std::move(fresh);
  }

  // One lock hold's work: walks the skeleton, renders changed blocks until `deadline` (at least
  // one), and commits when none is left. Returns whether it committed.
  template <typename TreeT>
  bool renderSlice(const TreeT& t, Clock::time_point deadline, UpdateStats* stats) {
    if (committed && (t.getResolution() != resolution_m || t.getTreeType() != tree_type)) {
      all_dirty = true;
    }
    scratch.clear();
    if (const auto* root = t.getRoot()) {
      const int key[3] = {0, 0, 0};
      walkSkeleton(t, root, 0, key);
    }
    const auto& roots = scratch.block_roots;
    if (all_dirty) {
      dirty.clear();
      for (const auto& r : roots) dirty.insert(dirty.end(), r.first);
      all_dirty = false;
    }
    // Blocks gone from the tree (pruned into a bigger leaf, a reset, a rebuild).
    for (auto it = blocks.begin(); it != blocks.end();) {
      const auto pos = std::lower_bound(
          roots.begin(), roots.end(), std::make_pair(it->first, static_cast<const void*>(nullptr)),
          [](const auto& a, const auto& b) { return a.first < b.first; });
      auto next = std::next(it);
      if (pos == roots.end() || pos->first != it->first) dropBlock(it);
      it = next;
    }
    // Dirty codes that are no block (inside a big leaf, or gone).
    for (auto it = dirty.begin(); it != dirty.end();) {
      const auto pos = std::lower_bound(
          roots.begin(), roots.end(), std::make_pair(*it, static_cast<const void*>(nullptr)),
          [](const auto& a, const auto& b) { return a.first < b.first; });
      it = (pos == roots.end() || pos->first != *it) ? dirty.erase(it) : std::next(it);
    }
    bool rendered_one = false;
    for (const auto& [code, node] : roots) {
      const bool cached = blocks.count(code) > 0;
      auto d = dirty.find(code);
      if (cached && d == dirty.end()) continue;
      if (rendered_one && Clock::now() > deadline) return false;
      renderBlock(t, code, static_cast<const typename TreeT::NodeType*>(node));
      if (d != dirty.end()) dirty.erase(d);
      rendered_one = true;
      ++stats->blocks_rendered;
    }
    // Consistent: commit the skeleton.
    Skeleton& sk = scratch;
    sk.tree_size = t.size();
    sk.node_bytes = t.memoryUsageNode();
    sk.inner_node_bytes = sizeof(typename TreeT::NodeType* [8]);
    sk.tree_bytes =
        sizeof(octomap::OcTreeBaseImpl<typename TreeT::NodeType, octomap::AbstractOccupancyOcTree>);
    const Skeleton& old = skeleton;
    const bool first = !committed;
    if (first || sk.binary != old.binary || sk.binary_inserts != old.binary_inserts)
      binary_dirty = true;
    if (first || sk.full != old.full || sk.full_inserts != old.full_inserts) full_dirty = true;
    if (first || !(sk.leaves == old.leaves)) {
      occupied_dirty = grid_dirty = ground_dirty = true;
    }
    std::swap(skeleton, scratch);
    committed = true;
    resolution_m = t.getResolution();
    tree_type = t.getTreeType();
    stats->blocks = blocks.size();
    return true;
  }

  bool renderSliceAny(const octomap::AbstractOccupancyOcTree& tree, Clock::time_point deadline,
                      UpdateStats* stats) {
    return internal::visitTree(tree,
                               [&](const auto& t) { return renderSlice(t, deadline, stats); });
  }

  // Outputs from the committed cache (no map needed).
  void assemble(MapRendering* out, UpdateStats* stats) {
    const Skeleton& sk = skeleton;
    if (binary_dirty || full_dirty) {
      for (const bool binary : {true, false}) {
        if (binary ? !binary_dirty : !full_dirty) continue;
        const std::string& literal = binary ? sk.binary : sk.full;
        const auto& inserts = binary ? sk.binary_inserts : sk.full_inserts;
        std::size_t total = literal.size();
        for (const auto& [pos, code] : inserts) {
          const Block& b = blocks.at(code);
          total += binary ? b.binary.size() : b.full.size();
        }
        auto data = std::make_shared<OctomapMessageData>();
        data->id = tree_type;
        data->resolution_m = resolution_m;
        data->binary = binary;
        data->data.reserve(total);
        std::size_t from = 0;
        for (const auto& [pos, code] : inserts) {
          data->data.append(literal, from, pos - from);
          const Block& b = blocks.at(code);
          data->data.append(binary ? b.binary : b.full);
          from = pos;
        }
        data->data.append(literal, from, std::string::npos);
        if (binary) {
          out->binary = std::move(data);
          ++out->binary_version;
        } else {
          out->full = std::move(data);
          ++out->full_version;
        }
      }
    }
    if (occupied_dirty) {
      auto voxels = std::make_shared<OccupiedVoxels>();
      voxels->levels.resize(kTreeDepth + 1);
      for (unsigned d = 0; d <= kTreeDepth; ++d) {
        voxels->levels[d].depth = d;
        voxels->levels[d].size_m = resolution_m * static_cast<double>(1 << (kTreeDepth - d));
      }
      const bool color = tree_type == "ColorOcTree";
      for (const BigLeaf& leaf : sk.leaves) {
        if (!leaf.occupied) continue;
        if (!(leaf.z > config.occupied.min_z_m && leaf.z < config.occupied.max_z_m)) continue;
        auto& level = voxels->levels[leaf.depth];
        level.centers_W.emplace_back(leaf.x, leaf.y, leaf.z);
        if (color) level.colors.push_back(leaf.color);
      }
      for (int l = 0; l < kBlockLevels; ++l) {
        auto& level = voxels->levels[kBlockDepth + l];
        std::size_t n = 0;
        for (const auto& [code, b] : blocks) n += b.centers[l].size();
        level.centers_W.reserve(n);
        if (color) level.colors.reserve(n);
        for (const auto& [code, b] : blocks) {
          level.centers_W.insert(level.centers_W.end(), b.centers[l].begin(), b.centers[l].end());
          if (color)
            level.colors.insert(level.colors.end(), b.colors[l].begin(), b.colors[l].end());
        }
      }
      out->occupied = std::move(voxels);
      ++out->occupied_version;
    }
    if (ground_dirty || !out->grid) {
      std::optional<double> ground;
      if (config.ground == GroundReference::kZero) {
        ground = 0.0;
      } else if (config.ground == GroundReference::kAuto) {
        ground = estimateGroundLevelFromLayers(layerAreas(), resolution_m, config.ground_options);
      }
      if (ground != out->ground_z_m || !out->grid) grid_dirty = true;
      out->ground_z_m = ground;
    }
    if (grid_dirty) {
      out->grid = std::make_shared<OccupancyGrid2D>(project(out->ground_z_m));
      ++out->grid_version;
    }
    // Counts: always (cheap).
    Counts total = block_counts;
    for (const BigLeaf& leaf : sk.leaves) {
      const std::int64_t voxels = std::int64_t{1} << (3 * (kTreeDepth - leaf.depth));
      ++total.leaves;
      total.known += voxels;
      if (leaf.occupied) total.occupied += voxels;
    }
    MapStats& s = out->stats;
    s.resolution_m = resolution_m;
    s.num_nodes = sk.tree_size;
    s.num_leaf_nodes = static_cast<std::size_t>(total.leaves);
    s.known_voxels = static_cast<std::size_t>(total.known);
    s.occupied_voxels = static_cast<std::size_t>(total.occupied);
    s.free_voxels = static_cast<std::size_t>(total.known - total.occupied);
    s.memory_bytes = sk.tree_bytes + sk.node_bytes * sk.tree_size +
                     (sk.tree_size - s.num_leaf_nodes) * sk.inner_node_bytes;
    stats->changed = binary_dirty || full_dirty || occupied_dirty || grid_dirty;
    binary_dirty = full_dirty = occupied_dirty = grid_dirty = ground_dirty = false;
  }

  // (z key, occupied area) of every layer with area, ascending: blocks and big leaves.
  std::vector<std::pair<int, double>> layerAreas() const {
    std::map<int, double> big;
    for (const BigLeaf& leaf : skeleton.leaves) {
      if (!leaf.occupied) continue;
      const int span = 1 << (kTreeDepth - leaf.depth);
      for (int z = leaf.key[2]; z < leaf.key[2] + span; ++z)
        big[z] += static_cast<double>(span) * span;
    }
    std::vector<std::pair<int, double>> out;
    auto b = big.begin();
    for (int z = 0; z < kLayers; ++z) {
      double area = static_cast<double>(layer_area[z]);
      if (b != big.end() && b->first == z) {
        area += b->second;
        ++b;
      }
      if (area > 0.0) out.emplace_back(z, area);
    }
    return out;
  }

  // projectMap from the blocks' masks and the big leaves.
  OccupancyGrid2D project(const std::optional<double>& ground_z) const {
    ProjectionConfig projection = config.projection;
    projection.ground_z_m = ground_z;
    const double min_z = projection.minZ(), max_z = projection.maxZ();
    OccupancyGrid2D grid;
    grid.resolution_m = resolution_m;
    int min_x = std::numeric_limits<int>::max(), min_y = min_x;
    int max_x = std::numeric_limits<int>::min(), max_y = max_x;
    for (const auto& [code, b] : blocks) {
      if (b.max_x < b.min_x) continue;
      min_x = std::min(min_x, b.min_x);
      min_y = std::min(min_y, b.min_y);
      max_x = std::max(max_x, b.max_x);
      max_y = std::max(max_y, b.max_y);
    }
    for (const BigLeaf& leaf : skeleton.leaves) {
      const int span = 1 << (kTreeDepth - leaf.depth);
      min_x = std::min(min_x, leaf.key[0]);
      min_y = std::min(min_y, leaf.key[1]);
      max_x = std::max(max_x, leaf.key[0] + span - 1);
      max_y = std::max(max_y, leaf.key[1] + span - 1);
    }
    if (max_x < min_x) return grid;  // empty map
    grid.fitToKeys(min_x, min_y, max_x, max_y);
    auto cell = [&](int kx, int ky) -> std::int8_t& {
      return grid.data[static_cast<std::size_t>(ky - min_y) * grid.width + (kx - min_x)];
    };
    for (const auto& [code, b] : blocks) {
      std::bitset<kBlockColumns> occupied, free;
      for (const Slot& s : b.slots) {
        if (!s.used || !(s.z + s.half > min_z && s.z - s.half < max_z)) continue;
        occupied |= s.occupied;
        free |= s.free;
      }
      if (occupied.none() && free.none()) continue;
      for (int y = 0; y < kBlockSide; ++y) {
        for (int x = 0; x < kBlockSide; ++x) {
          const std::size_t c = static_cast<std::size_t>(x + kBlockSide * y);
          const std::int8_t value = occupied[c] ? OccupancyGrid2D::kOccupied
                                    : free[c]   ? OccupancyGrid2D::kFree
                                                : OccupancyGrid2D::kUnknown;
          if (value == OccupancyGrid2D::kUnknown) continue;
          std::int8_t& v = cell(b.key0[0] + x, b.key0[1] + y);
          v = std::max(v, value);
        }
      }
    }
    for (const BigLeaf& leaf : skeleton.leaves) {
      if (!(leaf.z + leaf.half > min_z && leaf.z - leaf.half < max_z)) continue;
      const int span = 1 << (kTreeDepth - leaf.depth);
      const std::int8_t value = leaf.occupied ? OccupancyGrid2D::kOccupied : OccupancyGrid2D::kFree;
      for (int ky = leaf.key[1]; ky < leaf.key[1] + span; ++ky)
        for (int kx = leaf.key[0]; kx < leaf.key[0] + span; ++kx) {
          std::int8_t& v = cell(kx, ky);
          v = std::max(v, value);
        }
    }
    return grid;
  }
};

std::string IncrementalMapRenderer::Config::validate() const {
  std::ostringstream error;
  if (!(slice_s > 0.0)) {
    error << "slice_s = " << slice_s << ", expected > 0";
  } else if (max_slices < 1) {
    error << "max_slices = " << max_slices << ", expected >= 1";
  } else if (occupied.min_z_m > occupied.max_z_m) {
    error << "occupied.min_z_m = " << occupied.min_z_m
          << " exceeds occupied.max_z_m = " << occupied.max_z_m;
  }
  return error.str();
}

IncrementalMapRenderer::IncrementalMapRenderer(const Config& config) : config_(config) {
  const std::string error = config_.validate();
  if (!error.empty()) throw Error("IncrementalMapRenderer config: " + error);
  state_ = std::make_unique<State>(config_);
}

IncrementalMapRenderer::~IncrementalMapRenderer() = default;

void IncrementalMapRenderer::invalidate() { state_->all_dirty = true; }

IncrementalMapRenderer::UpdateStats IncrementalMapRenderer::update(
    const octomap::AbstractOccupancyOcTree& tree, const MapChanges& changes) {
  UpdateStats stats;
  State& s = *state_;
  s.noteChanges(changes);
  const auto start = Clock::now();
  s.renderSliceAny(tree, Clock::time_point::max(), &stats);
  stats.slices = 1;
  stats.locked_s = stats.longest_slice_s = seconds(Clock::now() - start);
  stats.rendered = true;
  const auto assemble_start = Clock::now();
  s.assemble(&rendering_, &stats);
  stats.assemble_s = seconds(Clock::now() - assemble_start);
  return stats;
}

IncrementalMapRenderer::UpdateStats IncrementalMapRenderer::update(OctomapMapper& mapper) {
  UpdateStats stats;
  State& s = *state_;
  if (!s.pending() && !mapper.hasChanges()) {
    stats.blocks = s.blocks.size();
    return stats;
  }
  const auto slice =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(config_.slice_s));
  for (int i = 0;; ++i) {
    const bool last = i + 1 >= config_.max_slices;
    double held_s = 0.0;
    const bool done =
        mapper.withMapAndChanges([&](const OctomapIntegrator& map, MapChanges changes) {
          const auto start = Clock::now();
          s.noteChanges(changes);
          const bool ok =
              s.renderSliceAny(map.tree(), last ? Clock::time_point::max() : start + slice, &stats);
          held_s = seconds(Clock::now() - start);
          return ok;
        });
    ++stats.slices;
    stats.locked_s += held_s;
    stats.longest_slice_s = std::max(stats.longest_slice_s, held_s);
    if (done) break;
    mapper.yieldToWriters();
  }
  stats.rendered = true;
  const auto assemble_start = Clock::now();
  s.assemble(&rendering_, &stats);
  stats.assemble_s = seconds(Clock::now() - assemble_start);
  return stats;
}

}  // namespace carve::mapping
