#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "carve_ros/core/geometry/robust_loss.h"
#include "carve_ros/core/geometry/sim3.h"

namespace carve::loop {

// A window (or keyframe) id as the caller numbers them; any int64, unique in one graph.
using NodeId = std::int64_t;
// Returned by the add*Edge calls; stays valid (and is never reused) after removeEdge.
using EdgeId = std::int64_t;

enum class EdgeKind { kOdometry, kLoop };
std::string edgeKindName(EdgeKind kind);  // "odometry" | "loop"

struct PoseGraphConfig {
  // Noise of a weight-1 edge, per error component. The error of an edge S_i_j is the Sim(3)
  // S_i_j_measured^-1 * S_W_i^-1 * S_W_j: its rotation angle (rad), its translation (in window
  // j's own units) and its log scale. A residual component is sqrt(weight) * error / sigma.
  double rotation_sigma_rad = 0.01;
  double translation_sigma = 0.02;
  double log_scale_sigma = 0.01;
  // Robust loss on the whitened 7-vector, per edge kind; the scale is in sigmas (a whitened
  // norm). Loop edges are the ones that can be wrong: a redescending loss there (Cauchy, Tukey,
  // Geman-McClure) lets a wrong one keep a large residual instead of bending the trajectory.
  // A true loop starts with the drift accumulated along it as its residual (tested: ~100
  // sigmas over a 50-window loop still closes with Cauchy 10); the scale must not be so small
  // that closing costs more than leaving a true loop open.
  geometry::RobustLoss loop_loss = geometry::RobustLoss::kCauchy;
  double loop_loss_scale = 10.0;
  geometry::RobustLoss odometry_loss = geometry::RobustLoss::kL2;
  double odometry_loss_scale = 10.0;
  // Ceres: Levenberg-Marquardt with this linear solver (a Ceres name, lower or upper case:
  // sparse_normal_cholesky, dense_normal_cholesky, dense_qr, dense_schur, sparse_schur,
  // iterative_schur, cgnr).
  std::string linear_solver = "sparse_normal_cholesky";
  int max_iterations = 100;
  double function_tolerance = 1e-8;
  double gradient_tolerance = 1e-10;
  double parameter_tolerance = 1e-8;
  int num_threads = 1;

  // Empty when valid, else what is wrong, naming the field.
  std::string validate() const;
};

struct PoseGraphEdge {
  EdgeId id = -1;
  EdgeKind kind = EdgeKind::kOdometry;
  NodeId from = 0;           // i
  NodeId to = 0;             // j
  geometry::Sim3 S_from_to;  // measured S_i_j: window j's frame into window i's
  double weight = 1.0;       // information scale (> 0): residual * sqrt(weight)
};

// An edge's error at the graph's current poses.
struct EdgeResidual {
  EdgeId edge = -1;
  EdgeKind kind = EdgeKind::kOdometry;
  double rotation_rad = 0.0;  // angle of the error rotation
  double translation = 0.0;   // norm of the error translation (window j's units)
  double log_scale = 0.0;     // |log of the error scale|
  double whitened = 0.0;      // norm of the weighted 7-vector residual, in sigmas
};

struct PoseGraphReport {
  int iterations = 0;         // Ceres iterations (successful and not), 0 when nothing was solved
  double initial_cost = 0.0;  // Ceres cost (0.5 * sum of robustified squared residuals)
  double final_cost = 0.0;
  double time_ms = 0.0;    // wall time of optimise(): problem build + solve + residuals
  double solver_ms = 0.0;  // of which Ceres' Solve()
  bool converged = false;  // Ceres reported convergence (true for a graph with no edges)
  std::string message;     // Ceres' termination message
  int num_nodes = 0;       // nodes in the problem (those touched by an edge)
  int num_edges = 0;
  std::vector<NodeId> fixed_nodes;           // held constant: explicit plus one per segment
  std::vector<EdgeResidual> edge_residuals;  // every edge, at the final poses, by edge id
};

// A Sim(3) pose graph: one node S_W_i per window (window i's frame into the global frame W),
// odometry edges between consecutive windows and loop edges, each a measured S_i_j with a
// weight. Solved with Ceres (auto-diff, quaternion + translation + log-scale manifold per node).
//
// Gauge: every connected segment keeps one node constant: an explicitly fixed one if it has
// any (setFixed), else its first-added node. Segments after a reset have no edge between them
// and so stay independent.
//
// Incremental: nodes and edges may be added or removed between optimise() calls; each call
// starts from the poses the last one left (warm start). Nodes are added with the pose the
// pipeline gives them (uncorrected). A new node joined by an odometry edge to a node that has
// already been through a solve (or follows one) starts in the corrected frame:
// correction(that node) * its own pose, so a chain of windows appended after a loop follows the
// correction instead of jumping back to the drifted frame. Before the first solve the poses
// are used as given.
//
// Not thread-safe: one thread owns the graph (the caller runs optimise() in its own thread).
class PoseGraph {
 public:
  explicit PoseGraph(const PoseGraphConfig& config = PoseGraphConfig{});

  // Throws carve::Error on a duplicate id or a bad pose (non-finite, scale <= 0, rotation not
  // orthonormal), naming the node.
  void addNode(NodeId id, const geometry::Sim3& S_W_i);
  // Throws carve::Error on an unknown node, i == j, a bad measurement or weight (non-finite
  // or <= 0), naming the edge's nodes. An odometry edge may re-seed a new node's start (see
  // above); a loop edge never does.
  EdgeId addOdometryEdge(NodeId i, NodeId j, const geometry::Sim3& S_i_j, double weight = 1.0);
  EdgeId addLoopEdge(NodeId i, NodeId j, const geometry::Sim3& S_i_j, double weight = 1.0);
  EdgeId addEdge(EdgeKind kind, NodeId i, NodeId j, const geometry::Sim3& S_i_j,
                 double weight = 1.0);
  // Throws carve::Error on an unknown or already removed edge.
  void removeEdge(EdgeId edge);
  // Holds a node constant (or releases it; the segment's gauge then falls back to its first
  // node). Throws carve::Error on an unknown node.
  void setFixed(NodeId id, bool fixed = true);

  // Solves; the poses move to the solution. Throws carve::Error on a Ceres failure to even
  // start (not on non-convergence: see the report).
  PoseGraphReport optimise();

  bool hasNode(NodeId id) const;
  bool hasEdge(EdgeId edge) const;  // added and not removed
  std::size_t numNodes() const { return nodes_.size(); }
  std::size_t numEdges() const { return num_active_edges_; }
  std::vector<NodeId> nodeIds() const;  // in the order they were added
  std::vector<EdgeId> edgeIds() const;  // active edges, in the order they were added

  // Throw carve::Error on an unknown node / edge.
  geometry::Sim3 pose(NodeId id) const;         // current S_W_i
  geometry::Sim3 initialPose(NodeId id) const;  // as added (the pipeline's, uncorrected)
  // S_W'_W: maps the frame the node was added in (the pipeline's drifted global frame) onto the
  // corrected one, so that pose(id) == correction(id) * initialPose(id). Identity until a solve
  // (or a seed, see above) moves the node.
  geometry::Sim3 correction(NodeId id) const;
  const PoseGraphEdge& edge(EdgeId edge) const;
  EdgeResidual edgeResidual(EdgeId edge) const;  // at the current poses

  const PoseGraphConfig& config() const { return config_; }

  // The 7-vector error [angle-axis (rad); translation; log scale] of a measured S_i_j between
  // poses S_W_i and S_W_j, unweighted: zero when S_W_i * S_i_j == S_W_j.
  static Eigen::Matrix<double, 7, 1> relativeError(const geometry::Sim3& S_i_j,
                                                   const geometry::Sim3& S_W_i,
                                                   const geometry::Sim3& S_W_j);

 private:
  struct Node {
    NodeId id = 0;
    geometry::Sim3 initial;
    std::array<double, 8> x{};  // quaternion (x, y, z, w as Eigen stores it), t, log scale
    bool fixed = false;         // explicitly
    bool follows = false;       // has been through a solve, or was seeded from such a node
  };
  struct Edge {
    PoseGraphEdge data;
    std::size_t from = 0;  // node indices
    std::size_t to = 0;
    bool active = true;
  };

  std::size_t nodeIndex(NodeId id, const char* what) const;
  // Starts node k in the frame node ref has been corrected into.
  void seedFrom(std::size_t k, std::size_t ref);
  const Edge& activeEdge(EdgeId edge, const char* what) const;
  EdgeResidual residualOf(const Edge& edge) const;
  // The node indices held constant in this solve (explicit + one per segment).
  std::vector<bool> gaugeNodes() const;

  const PoseGraphConfig config_;
  std::vector<Node> nodes_;
  std::unordered_map<NodeId, std::size_t> index_;
  std::vector<Edge> edges_;  // indexed by EdgeId
  std::size_t num_active_edges_ = 0;
};

}  // namespace carve::loop
