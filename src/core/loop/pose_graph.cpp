#include "carve_ros/core/loop/pose_graph.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <sstream>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Geometry>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/rotation.h"

namespace carve::loop {
namespace {

using geometry::RobustLoss;
using geometry::Sim3;
using Vector7d = Eigen::Matrix<double, 7, 1>;

// The error of a measured S_i_j between node states xi, xj (quaternion xyzw, t, log scale):
// E = S_m^-1 * S_i^-1 * S_j as [angle-axis; translation; log scale], scaled per component.
struct Sim3EdgeCost {
  Sim3EdgeCost(const Sim3& S_i_j, const Vector7d& scale)
      : q_m_inv(Eigen::Quaterniond(S_i_j.R).normalized().conjugate()),
        t_m(S_i_j.t),
        inv_s_m(1.0 / S_i_j.scale),
        log_s_m(std::log(S_i_j.scale)),
        scale(scale) {}

  template <typename T>
  bool operator()(const T* xi, const T* xj, T* residual) const {
    using std::exp;
    using Vec3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Eigen::Quaternion<T>> q_i(xi);
    const Eigen::Map<const Eigen::Quaternion<T>> q_j(xj);
    const Eigen::Map<const Vec3> t_i(xi + 4);
    const Eigen::Map<const Vec3> t_j(xj + 4);
    // S_i^-1 * S_j.
    const Eigen::Quaternion<T> q_i_inv = q_i.conjugate();
    const Eigen::Quaternion<T> q_ij = q_i_inv * q_j;
    const Vec3 t_ij = (q_i_inv * (t_j - t_i)) * exp(-xi[7]);
    const T log_s_ij = xj[7] - xi[7];
    // S_m^-1 * (S_i^-1 * S_j).
    const Eigen::Quaternion<T> q_m_inv_t = q_m_inv.cast<T>();
    const Eigen::Quaternion<T> q_err = q_m_inv_t * q_ij;
    const Vec3 t_err = (q_m_inv_t * (t_ij - t_m.cast<T>())) * T(inv_s_m);
    const T wxyz[4] = {q_err.w(), q_err.x(), q_err.y(), q_err.z()};
    T angle_axis[3];
    ceres::QuaternionToAngleAxis(wxyz, angle_axis);
    for (int k = 0; k < 3; ++k) {
      residual[k] = angle_axis[k] * T(scale[k]);
      residual[3 + k] = t_err[k] * T(scale[3 + k]);
    }
    residual[6] = (log_s_ij - T(log_s_m)) * T(scale[6]);
    return true;
  }

  Eigen::Quaterniond q_m_inv;
  Eigen::Vector3d t_m;
  double inv_s_m;
  double log_s_m;
  Vector7d scale;
};

// Geman-McClure on the squared norm s: rho(s) = c^2 s / (c^2 + s) (Ceres has none).
class GemanMcClureLoss : public ceres::LossFunction {
 public:
  explicit GemanMcClureLoss(double c) : c2_(c * c) {}
  void Evaluate(double s, double rho[3]) const override {
    const double d = c2_ + s;
    rho[0] = c2_ * s / d;
    rho[1] = c2_ * c2_ / (d * d);
    rho[2] = -2.0 * c2_ * c2_ / (d * d * d);
  }

 private:
  double c2_;
};

std::unique_ptr<ceres::LossFunction> makeLoss(RobustLoss loss, double c) {
  switch (loss) {
    case RobustLoss::kL2:
      return nullptr;
    case RobustLoss::kHuber:
      return std::make_unique<ceres::HuberLoss>(c);
    case RobustLoss::kCauchy:
      return std::make_unique<ceres::CauchyLoss>(c);
    case RobustLoss::kTukey:
      return std::make_unique<ceres::TukeyLoss>(c);
    case RobustLoss::kGemanMcClure:
      return std::make_unique<GemanMcClureLoss>(c);
  }
  return nullptr;
}

ceres::Solver::Options solverOptions(const PoseGraphConfig& config) {
  ceres::Solver::Options options;
  options.minimizer_type = ceres::TRUST_REGION;
  options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  ceres::StringToLinearSolverType(config.linear_solver, &options.linear_solver_type);
  options.max_num_iterations = config.max_iterations;
  options.function_tolerance = config.function_tolerance;
  options.gradient_tolerance = config.gradient_tolerance;
  options.parameter_tolerance = config.parameter_tolerance;
  options.num_threads = config.num_threads;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  return options;
}

std::array<double, 8> stateFromSim3(const Sim3& S) {
  const Eigen::Quaterniond q = Eigen::Quaterniond(S.R).normalized();
  return {q.x(), q.y(), q.z(), q.w(), S.t.x(), S.t.y(), S.t.z(), std::log(S.scale)};
}

Sim3 sim3FromState(const std::array<double, 8>& x) {
  Sim3 S;
  S.R = Eigen::Quaterniond(x[3], x[0], x[1], x[2]).normalized().toRotationMatrix();
  S.t = Eigen::Vector3d(x[4], x[5], x[6]);
  S.scale = std::exp(x[7]);
  return S;
}

// Empty when S is a usable similarity, else what is wrong with it.
std::string sim3Problem(const Sim3& S) {
  std::ostringstream why;
  if (!std::isfinite(S.scale) || !S.R.allFinite() || !S.t.allFinite()) {
    why << "a finite Sim3, got non-finite values (scale " << S.scale << ")";
  } else if (!(S.scale > 0.0)) {
    why << "scale > 0, got " << S.scale;
  } else {
    const double orth = (S.R.transpose() * S.R - Eigen::Matrix3d::Identity()).norm();
    const double det = S.R.determinant();
    if (orth > 1e-6 || det < 0.0) {
      why << "a rotation (orthonormal, det +1), got orthogonality error " << orth << " and det "
          << det;
    }
  }
  return why.str();
}

Vector7d componentScale(const PoseGraphConfig& config, double weight) {
  const double w = std::sqrt(weight);
  Vector7d scale;
  scale << Eigen::Vector3d::Constant(w / config.rotation_sigma_rad),
      Eigen::Vector3d::Constant(w / config.translation_sigma), w / config.log_scale_sigma;
  return scale;
}

std::string positive(const char* name, double value) {
  if (std::isfinite(value) && value > 0.0) return "";
  std::ostringstream why;
  why << "PoseGraphConfig." << name << ": expected a finite value > 0, got " << value;
  return why.str();
}

}  // namespace

std::string edgeKindName(EdgeKind kind) { return kind == EdgeKind::kLoop ? "loop" : "odometry"; }

std::string PoseGraphConfig::validate() const {
  for (const auto& [name, value] :
       std::vector<std::pair<const char*, double>>{{"rotation_sigma_rad", rotation_sigma_rad},
                                                   {"translation_sigma", translation_sigma},
                                                   {"log_scale_sigma", log_scale_sigma},
                                                   {"loop_loss_scale", loop_loss_scale},
                                                   {"odometry_loss_scale", odometry_loss_scale},
                                                   {"function_tolerance", function_tolerance},
                                                   {"gradient_tolerance", gradient_tolerance},
                                                   {"parameter_tolerance", parameter_tolerance}}) {
    const std::string why = positive(name, value);
    if (!why.empty()) return why;
  }
  if (max_iterations < 1) {
    return "PoseGraphConfig.max_iterations: expected >= 1, got " + std::to_string(max_iterations);
  }
  if (num_threads < 1) {
    return "PoseGraphConfig.num_threads: expected >= 1, got " + std::to_string(num_threads);
  }
  ceres::LinearSolverType type;
  if (!ceres::StringToLinearSolverType(linear_solver, &type)) {
    return "PoseGraphConfig.linear_solver: expected a Ceres linear solver (sparse_normal_cholesky, "
           "dense_normal_cholesky, dense_qr, dense_schur, sparse_schur, iterative_schur, cgnr), "
           "got '" +
           linear_solver + "'";
  }
  std::string ceres_error;
  if (!solverOptions(*this).IsValid(&ceres_error)) {
    return "PoseGraphConfig: Ceres rejects these options (linear_solver '" + linear_solver +
           "'): " + ceres_error;
  }
  return "";
}

PoseGraph::PoseGraph(const PoseGraphConfig& config) : config_(config) {
  const std::string why = config_.validate();
  if (!why.empty()) throw Error("PoseGraph: " + why);
}

void PoseGraph::addNode(NodeId id, const Sim3& S_W_i) {
  if (index_.count(id) != 0) {
    throw Error("PoseGraph::addNode: node " + std::to_string(id) + " exists already");
  }
  const std::string why = sim3Problem(S_W_i);
  if (!why.empty()) {
    throw Error("PoseGraph::addNode: node " + std::to_string(id) + ": expected " + why);
  }
  Node node;
  node.id = id;
  node.initial = S_W_i;
  node.x = stateFromSim3(S_W_i);
  index_.emplace(id, nodes_.size());
  nodes_.push_back(node);
}

EdgeId PoseGraph::addOdometryEdge(NodeId i, NodeId j, const Sim3& S_i_j, double weight) {
  return addEdge(EdgeKind::kOdometry, i, j, S_i_j, weight);
}

EdgeId PoseGraph::addLoopEdge(NodeId i, NodeId j, const Sim3& S_i_j, double weight) {
  return addEdge(EdgeKind::kLoop, i, j, S_i_j, weight);
}

EdgeId PoseGraph::addEdge(EdgeKind kind, NodeId i, NodeId j, const Sim3& S_i_j, double weight) {
  const std::string name = "PoseGraph::addEdge: " + edgeKindName(kind) + " edge " +
                           std::to_string(i) + " -> " + std::to_string(j);
  for (const NodeId id : {i, j}) {
    if (index_.count(id) == 0) {
      throw Error(name + ": expected a known node, node " + std::to_string(id) +
                  " was never added");
    }
  }
  if (i == j) throw Error(name + ": expected two different nodes");
  const std::string why = sim3Problem(S_i_j);
  if (!why.empty()) throw Error(name + ": expected a measurement with " + why);
  if (!std::isfinite(weight) || !(weight > 0.0)) {
    std::ostringstream msg;
    msg << name << ": expected a finite weight > 0, got " << weight;
    throw Error(msg.str());
  }
  Edge edge;
  edge.data.id = static_cast<EdgeId>(edges_.size());
  edge.data.kind = kind;
  edge.data.from = i;
  edge.data.to = j;
  edge.data.S_from_to = S_i_j;
  edge.data.weight = weight;
  edge.from = index_.at(i);
  edge.to = index_.at(j);
  if (kind == EdgeKind::kOdometry) {
    if (!nodes_[edge.to].follows && nodes_[edge.from].follows) {
      seedFrom(edge.to, edge.from);
    } else if (!nodes_[edge.from].follows && nodes_[edge.to].follows) {
      seedFrom(edge.from, edge.to);
    }
  }
  edges_.push_back(edge);
  ++num_active_edges_;
  return edge.data.id;
}

void PoseGraph::seedFrom(std::size_t k, std::size_t ref) {
  const Sim3 correction = sim3FromState(nodes_[ref].x) * nodes_[ref].initial.inverse();
  nodes_[k].x = stateFromSim3(correction * nodes_[k].initial);
  nodes_[k].follows = true;
}

void PoseGraph::removeEdge(EdgeId edge) {
  activeEdge(edge, "removeEdge");
  edges_[static_cast<std::size_t>(edge)].active = false;
  --num_active_edges_;
}

void PoseGraph::setFixed(NodeId id, bool fixed) { nodes_[nodeIndex(id, "setFixed")].fixed = fixed; }

bool PoseGraph::hasNode(NodeId id) const { return index_.count(id) != 0; }

bool PoseGraph::hasEdge(EdgeId edge) const {
  return edge >= 0 && static_cast<std::size_t>(edge) < edges_.size() &&
         edges_[static_cast<std::size_t>(edge)].active;
}

std::vector<NodeId> PoseGraph::nodeIds() const {
  std::vector<NodeId> ids;
  ids.reserve(nodes_.size());
  for (const Node& node : nodes_) ids.push_back(node.id);
  return ids;
}

std::vector<EdgeId> PoseGraph::edgeIds() const {
  std::vector<EdgeId> ids;
  ids.reserve(num_active_edges_);
  for (const Edge& edge : edges_) {
    if (edge.active) ids.push_back(edge.data.id);
  }
  return ids;
}

Sim3 PoseGraph::pose(NodeId id) const { return sim3FromState(nodes_[nodeIndex(id, "pose")].x); }

Sim3 PoseGraph::initialPose(NodeId id) const {
  return nodes_[nodeIndex(id, "initialPose")].initial;
}

Sim3 PoseGraph::correction(NodeId id) const {
  const Node& node = nodes_[nodeIndex(id, "correction")];
  return sim3FromState(node.x) * node.initial.inverse();
}

const PoseGraphEdge& PoseGraph::edge(EdgeId edge) const { return activeEdge(edge, "edge").data; }

EdgeResidual PoseGraph::edgeResidual(EdgeId edge) const {
  return residualOf(activeEdge(edge, "edgeResidual"));
}

Eigen::Matrix<double, 7, 1> PoseGraph::relativeError(const Sim3& S_i_j, const Sim3& S_W_i,
                                                     const Sim3& S_W_j) {
  const Sim3 E = S_i_j.inverse() * S_W_i.inverse() * S_W_j;
  Vector7d e;
  e << geometry::axisAngleFromRotation(E.R), E.t, std::log(E.scale);
  return e;
}

std::size_t PoseGraph::nodeIndex(NodeId id, const char* what) const {
  const auto it = index_.find(id);
  if (it == index_.end()) {
    throw Error(std::string("PoseGraph::") + what + ": expected a known node, node " +
                std::to_string(id) + " was never added");
  }
  return it->second;
}

const PoseGraph::Edge& PoseGraph::activeEdge(EdgeId edge, const char* what) const {
  if (edge < 0 || static_cast<std::size_t>(edge) >= edges_.size()) {
    throw Error(std::string("PoseGraph::") + what + ": expected a known edge, edge " +
                std::to_string(edge) + " was never added");
  }
  const Edge& e = edges_[static_cast<std::size_t>(edge)];
  if (!e.active) {
    throw Error(std::string("PoseGraph::") + what + ": expected an active edge, edge " +
                std::to_string(edge) + " was removed");
  }
  return e;
}

EdgeResidual PoseGraph::residualOf(const Edge& edge) const {
  // Unweighted components from the same functor the solver uses, then the whitened norm.
  const Sim3EdgeCost unit(edge.data.S_from_to, Vector7d::Ones());
  Vector7d e;
  unit(nodes_[edge.from].x.data(), nodes_[edge.to].x.data(), e.data());
  EdgeResidual r;
  r.edge = edge.data.id;
  r.kind = edge.data.kind;
  r.rotation_rad = e.head<3>().norm();
  r.translation = e.segment<3>(3).norm();
  r.log_scale = std::abs(e[6]);
  r.whitened = e.cwiseProduct(componentScale(config_, edge.data.weight)).norm();
  return r;
}

std::vector<bool> PoseGraph::gaugeNodes() const {
  // Union-find over the active edges; each segment (component with an edge) keeps its
  // explicitly fixed nodes, or else its first-added node, constant.
  std::vector<std::size_t> parent(nodes_.size());
  std::iota(parent.begin(), parent.end(), 0);
  const auto find = [&parent](std::size_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  std::vector<bool> touched(nodes_.size(), false);
  for (const Edge& edge : edges_) {
    if (!edge.active) continue;
    touched[edge.from] = touched[edge.to] = true;
    const std::size_t a = find(edge.from), b = find(edge.to);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);  // the root is the first-added node
  }
  std::vector<bool> fixed(nodes_.size(), false);
  std::vector<bool> segment_has_fixed(nodes_.size(), false);
  for (std::size_t k = 0; k < nodes_.size(); ++k) {
    if (touched[k] && nodes_[k].fixed) {
      fixed[k] = true;
      segment_has_fixed[find(k)] = true;
    }
  }
  for (std::size_t k = 0; k < nodes_.size(); ++k) {
    if (touched[k] && find(k) == k && !segment_has_fixed[k]) fixed[k] = true;
  }
  return fixed;
}

PoseGraphReport PoseGraph::optimise() {
  const auto start = std::chrono::steady_clock::now();
  PoseGraphReport report;
  report.num_edges = static_cast<int>(num_active_edges_);

  const std::unique_ptr<ceres::LossFunction> loop_loss =
      makeLoss(config_.loop_loss, config_.loop_loss_scale);
  const std::unique_ptr<ceres::LossFunction> odometry_loss =
      makeLoss(config_.odometry_loss, config_.odometry_loss_scale);
  ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<4>> manifold;

  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<bool> in_problem(nodes_.size(), false);
  for (const Edge& edge : edges_) {
    if (!edge.active) continue;
    auto* cost = new ceres::AutoDiffCostFunction<Sim3EdgeCost, 7, 8, 8>(
        new Sim3EdgeCost(edge.data.S_from_to, componentScale(config_, edge.data.weight)));
    ceres::LossFunction* loss =
        edge.data.kind == EdgeKind::kLoop ? loop_loss.get() : odometry_loss.get();
    double* xi = nodes_[edge.from].x.data();
    double* xj = nodes_[edge.to].x.data();
    problem.AddResidualBlock(cost, loss, xi, xj);
    for (const std::size_t k : {edge.from, edge.to}) {
      if (!in_problem[k]) {
        problem.SetManifold(nodes_[k].x.data(), &manifold);
        in_problem[k] = true;
      }
    }
  }
  const std::vector<bool> fixed = gaugeNodes();
  for (std::size_t k = 0; k < nodes_.size(); ++k) {
    if (!in_problem[k]) continue;
    ++report.num_nodes;
    if (fixed[k]) {
      problem.SetParameterBlockConstant(nodes_[k].x.data());
      report.fixed_nodes.push_back(nodes_[k].id);
    }
  }

  if (num_active_edges_ == 0) {
    report.converged = true;
    report.message = "no edges: nothing to solve";
  } else {
    ceres::Solver::Summary summary;
    ceres::Solve(solverOptions(config_), &problem, &summary);
    if (summary.termination_type == ceres::FAILURE && summary.iterations.empty()) {
      throw Error("PoseGraph::optimise: Ceres failed: " + summary.message);
    }
    report.iterations = static_cast<int>(summary.iterations.size()) - 1;  // [0] is the start
    report.solver_ms = 1e3 * summary.total_time_in_seconds;
    report.initial_cost = summary.initial_cost;
    report.final_cost = summary.final_cost;
    report.converged = summary.termination_type == ceres::CONVERGENCE;
    report.message = summary.message;
    // The manifold keeps quaternions unit only to first order: renormalise for the next start.
    for (std::size_t k = 0; k < nodes_.size(); ++k) {
      if (!in_problem[k]) continue;
      Eigen::Map<Eigen::Quaterniond> q(nodes_[k].x.data());
      q.normalize();
      nodes_[k].follows = true;
    }
  }
  report.edge_residuals.reserve(num_active_edges_);
  for (const Edge& edge : edges_) {
    if (edge.active) report.edge_residuals.push_back(residualOf(edge));
  }
  report.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace carve::loop
