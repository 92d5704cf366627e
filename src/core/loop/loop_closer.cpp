#include "carve_ros/core/loop/loop_closer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/geometry/weighted_median.h"

namespace carve::loop {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

double msSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

double angleDeg(const Eigen::Matrix3d& R) { return Eigen::AngleAxisd(R).angle() * kRadToDeg; }

Eigen::Isometry3d toPose(const geometry::Sim3& S) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = S.R;
  T.translation() = S.t;
  return T;
}

// NaN when no pixel is valid.
double medianDepth(const cv::Mat& depth) {
  std::vector<double> values;
  for (int v = 0; v < depth.rows; v += 2) {
    const float* row = depth.ptr<float>(v);
    for (int u = 0; u < depth.cols; u += 2)
      if (geometry::validDepth(row[u])) values.push_back(row[u]);
  }
  return geometry::median(std::move(values));
}

// The loop window's prediction of one frame on the anchors' half grid.
engine::FramePrediction onHalfGrid(const engine::FramePrediction& p) {
  engine::FramePrediction half;
  half.depth = halfGrid(p.depth);
  half.depth_conf = halfGrid(p.depth_conf);
  half.T_C_W = p.T_C_W;
  half.camera = halfGridCamera(p.camera);
  return half;
}

}  // namespace

RevisitConfig LoopClosureConfig::defaultRevisit() {
  RevisitConfig c;
  c.min_relative_inliers = 0.3;
  c.min_similarity = 0.2;
  c.max_checks = 8;
  return c;
}

stream::WindowAlignerConfig LoopClosureConfig::defaultAlignment() {
  stream::WindowAlignerConfig c;
  c.pixel_stride = 2;  // on the half grid: the chain's stride 4 at full resolution
  return c;
}

std::string LoopClosureConfig::validate() const {
  std::ostringstream out;
  if (const std::string e = revisit.validate(); !e.empty()) out << "revisit: " << e;
  if (const std::string e = graph.validate(); !e.empty()) out << "graph: " << e;
  if (const std::string e = store.validate(); !e.empty()) out << "store: " << e;
  if (const std::string e = alignment.validate(); !e.empty()) out << "alignment: " << e;
  if (side_keyframes < 2) out << "side_keyframes must be >= 2, got " << side_keyframes << "; ";
  if (2 * side_keyframes > revisit.min_keyframe_gap + 1) {
    out << "side_keyframes (" << side_keyframes << ") must leave the two sides apart: "
        << "2 * side_keyframes <= revisit.min_keyframe_gap + 1 (" << revisit.min_keyframe_gap
        << "); ";
  }
  if (keyframes_between_loops < 0)
    out << "keyframes_between_loops must be >= 0, got " << keyframes_between_loops << "; ";
  if (max_proximity_checks < 1)
    out << "max_proximity_checks must be >= 1, got " << max_proximity_checks << "; ";
  auto positive = [&out](const char* name, double v) {
    if (!(v > 0.0) || !std::isfinite(v)) out << name << " must be > 0, got " << v << "; ";
  };
  positive("max_drift_per_path", max_drift_per_path);
  positive("min_drift_floor_depth", min_drift_floor_depth);
  positive("max_drift_deg", max_drift_deg);
  positive("max_baseline_depth", max_baseline_depth);
  positive("max_side_rotation_deg", max_side_rotation_deg);
  positive("max_loop_residual_sigmas", max_loop_residual_sigmas);
  positive("loop_weight", loop_weight);
  auto fraction = [&out](const char* name, double v) {
    if (!(v >= 0.0 && v <= 1.0)) out << name << " must be in [0, 1], got " << v << "; ";
  };
  fraction("min_covisible", min_covisible);
  fraction("min_depth_agreement", min_depth_agreement);
  // Its fields by their full name: depth_agreement.tolerance ...
  if (const std::string e = depth_agreement.validate(); !e.empty()) out << "depth_agreement." << e;
  return out.str();
}

LoopCloser::LoopCloser(const Config& config, stream::WindowEngine& engine,
                       std::optional<geometry::PinholeCamera> camera)
    : config_(config), engine_(engine), camera_(camera), store_(config.store) {
  if (const std::string err = config_.validate(); !err.empty())
    throw Error("LoopClosureConfig: " + err);
  reset();
}

void LoopCloser::reset() {
  detector_ = std::make_unique<RevisitDetector>(config_.revisit, camera_);
  graph_ = std::make_unique<PoseGraph>(config_.graph);
  store_.clear();
  segment_ = -1;
  previous_keyframe_.reset();
  keyframes_since_loop_ = 0;
  stamps_.clear();
  path_length_.clear();
  last_stamp_ns_ = std::numeric_limits<std::int64_t>::min();
  last_keyframe_id_ = std::numeric_limits<std::int64_t>::min();
}

std::vector<LoopEvent> LoopCloser::addWindow(const stream::WindowResult& window) {
  std::vector<LoopEvent> events;
  if (window.rejected || window.frames.empty()) return events;
  if (window.segment != segment_) {
    // A new graph component: no odometry edge across a reset or a recovery seam.
    segment_ = window.segment;
    previous_keyframe_.reset();
    stamps_.clear();
    path_length_.clear();
  }
  for (const stream::FrameOutput& output : window.frames) {
    if (output.stamp_ns <= last_stamp_ns_ || output.keyframe_id <= last_keyframe_id_) {
      ++stats_.out_of_order;
      continue;
    }
    last_stamp_ns_ = output.stamp_ns;
    last_keyframe_id_ = output.keyframe_id;
    addKeyframe(output, window.segment);
    const auto t0 = std::chrono::steady_clock::now();
    const RevisitResult revisit =
        detector_->addAndDetect(output.keyframe_id, output.stamp_ns, output.source.rgb);
    stats_.descriptor_ms = msSince(t0);
    ++keyframes_since_loop_;
    // Candidates of this segment whose neighbourhood is still stored.
    const RevisitCandidate* best = nullptr;
    for (const RevisitCandidate& c : revisit.accepted) {
      const StoredKeyframe* k = store_.find(c.keyframe_id);
      if (k != nullptr && k->segment == segment_ && stamps_.count(c.keyframe_id)) {
        best = &c;
        break;
      }
    }
    std::optional<RevisitCandidate> near;
    if (best == nullptr && config_.proximity_candidates &&
        keyframes_since_loop_ >= config_.keyframes_between_loops) {
      near = proximityCandidate(output.keyframe_id);
      if (near) {
        best = &*near;
        ++stats_.proximity_revisits;
      }
    }
    if (best == nullptr) continue;
    ++stats_.revisits;
    if (keyframes_since_loop_ < config_.keyframes_between_loops) continue;
    keyframes_since_loop_ = 0;
    events.push_back(closeLoop(output.keyframe_id, *best, near.has_value()));
  }
  return events;
}

void LoopCloser::addKeyframe(const stream::FrameOutput& output, int segment) {
  ++stats_.keyframes;
  store_.add(output, segment);
  const geometry::Sim3 S_W_k = geometry::Sim3::fromIsometry(output.T_W_C);
  graph_->addNode(output.keyframe_id, S_W_k);
  double path = 0.0;
  if (previous_keyframe_) {
    const geometry::Sim3 S_W_p = graph_->initialPose(*previous_keyframe_);
    graph_->addOdometryEdge(*previous_keyframe_, output.keyframe_id, S_W_p.inverse() * S_W_k);
    path = path_length_[*previous_keyframe_] + (S_W_k.t - S_W_p.t).norm();
  }
  path_length_[output.keyframe_id] = path;
  stamps_[output.keyframe_id] = output.stamp_ns;
  previous_keyframe_ = output.keyframe_id;
}

std::optional<RevisitCandidate> LoopCloser::proximityCandidate(std::int64_t keyframe_b) {
  // stamps_ holds this segment's keyframes in id order: those at least min_keyframe_gap
  // keyframes and min_time_gap_s before b, oldest first.
  const auto gap = static_cast<std::size_t>(config_.revisit.min_keyframe_gap);
  if (stamps_.size() <= gap) return std::nullopt;
  const StoredKeyframe* b = store_.find(keyframe_b);
  if (b == nullptr || !graph_->hasNode(keyframe_b)) return std::nullopt;
  const stream::AnchorFrame anchor_b = KeyframeStore::anchor(*b);
  const geometry::Sim3 S_W_b = graph_->pose(keyframe_b);
  // In corrected world units: b's depth is in its own, which the graph re-scales.
  const double radius = config_.max_baseline_depth * medianDepth(anchor_b.depth) * S_W_b.scale;
  if (!(radius > 0.0)) return std::nullopt;
  const double min_cos = std::cos(config_.revisit.max_view_angle_deg / kRadToDeg);
  const auto min_gap_ns =
      static_cast<std::int64_t>(std::llround(config_.revisit.min_time_gap_s * 1e9));

  // The pose tests are cheap; the covisibility test reprojects a depth map: at most
  // max_proximity_checks of them per keyframe.
  int checks_left = config_.max_proximity_checks;
  std::size_t left = stamps_.size() - gap;
  for (auto it = stamps_.begin(); checks_left > 0 && left > 0 && it != stamps_.end();
       ++it, --left) {
    const auto& [id, stamp] = *it;
    if (stamp > b->stamp_ns - min_gap_ns) break;
    const StoredKeyframe* a = store_.find(id);
    if (a == nullptr || !graph_->hasNode(id)) continue;
    const geometry::Sim3 S_W_a = graph_->pose(id);
    if ((S_W_a.t - S_W_b.t).norm() > radius) continue;
    if (S_W_a.R.col(2).dot(S_W_b.R.col(2)) < min_cos) continue;
    --checks_left;
    ++stats_.proximity_checks;
    const stream::AnchorFrame anchor_a = KeyframeStore::anchor(*a);
    const DepthAgreement overlap =
        measureDepthAgreement(anchor_a.depth, anchor_a.camera, anchor_b.depth, anchor_b.camera,
                              S_W_a.inverse() * S_W_b, config_.depth_agreement);
    if (overlap.covisibleFraction() < config_.min_covisible) continue;
    RevisitCandidate candidate;
    candidate.keyframe_id = id;
    candidate.stamp_ns = stamp;
    return candidate;
  }
  return std::nullopt;
}

LoopEvent LoopCloser::closeLoop(std::int64_t keyframe_b, const RevisitCandidate& candidate,
                                bool by_proximity) {
  LoopEvent event;
  event.by_proximity = by_proximity;
  event.segment = segment_;
  event.keyframe_a = candidate.keyframe_id;
  event.keyframe_b = keyframe_b;
  event.stamp_a = stampOf(candidate.keyframe_id);
  event.stamp_b = stampOf(keyframe_b);
  event.similarity = candidate.similarity;
  event.inliers = candidate.check.inliers;
  ++stats_.loop_windows;
  const auto t0 = std::chrono::steady_clock::now();
  const std::optional<geometry::Sim3> S_a_b = measure(candidate.keyframe_id, keyframe_b, &event);
  event.measure_ms = msSince(t0);
  if (S_a_b) {
    const EdgeId edge =
        graph_->addLoopEdge(candidate.keyframe_id, keyframe_b, *S_a_b, config_.loop_weight);
    solve(&event);
    const EdgeResidual residual = graph_->edgeResidual(edge);
    if (residual.whitened > config_.max_loop_residual_sigmas) {
      // The graph would not bend to it: the loop disagrees with everything else we know.
      graph_->removeEdge(edge);
      solve(&event);
      std::ostringstream why;
      why << "inconsistent with the graph: " << residual.whitened << " sigmas after the solve (max "
          << config_.max_loop_residual_sigmas << ")";
      event.reason = why.str();
    } else {
      event.accepted = true;
    }
  }
  event.graph_nodes = static_cast<int>(graph_->numNodes());
  event.graph_edges = static_cast<int>(graph_->numEdges());
  ++(event.accepted ? stats_.accepted : stats_.rejected);
  return event;
}

std::optional<geometry::Sim3> LoopCloser::measure(std::int64_t keyframe_a, std::int64_t keyframe_b,
                                                  LoopEvent* event) {
  const int n = config_.side_keyframes;
  // Side A centred on the revisited keyframe, side B ending at the current one.
  std::vector<std::int64_t> side_a = store_.idsBetween(keyframe_a - n, keyframe_a + n, segment_);
  std::vector<std::int64_t> side_b = store_.idsBetween(keyframe_b - 3 * n, keyframe_b, segment_);
  side_a.erase(std::remove_if(side_a.begin(), side_a.end(),
                              [&](std::int64_t id) { return id >= side_b.front(); }),
               side_a.end());
  while (static_cast<int>(side_a.size()) > n) {
    // Drop the end further from keyframe_a.
    if (keyframe_a - side_a.front() > side_a.back() - keyframe_a)
      side_a.erase(side_a.begin());
    else
      side_a.pop_back();
  }
  if (static_cast<int>(side_b.size()) > n) side_b.erase(side_b.begin(), side_b.end() - n);
  if (static_cast<int>(side_a.size()) < 2 || static_cast<int>(side_b.size()) < 2) {
    event->reason = "too few stored keyframes around the two places";
    return std::nullopt;
  }

  std::vector<Frame> frames;
  std::vector<const StoredKeyframe*> stored;
  for (const auto* ids : {&side_a, &side_b}) {
    for (std::int64_t id : *ids) {
      stored.push_back(store_.find(id));
      frames.push_back(store_.frame(*stored.back()));
    }
  }
  engine::WindowPrediction prediction;
  try {
    prediction = engine_.predict(frames);
  } catch (const Cancelled&) {
    throw;
  } catch (const std::exception& e) {
    event->reason = std::string("engine failed on the loop window: ") + e.what();
    return std::nullopt;
  }
  if (prediction.frames.size() != frames.size()) {
    event->reason = "the engine returned " + std::to_string(prediction.frames.size()) +
                    " frames for a loop window of " + std::to_string(frames.size());
    return std::nullopt;
  }

  stream::WindowAligner aligner(config_.alignment);
  std::vector<stream::AnchorFrame> anchors;  // of the side last aligned
  auto alignSide = [&](std::size_t begin, std::size_t end, stream::AlignmentReport* report) {
    anchors.clear();
    std::vector<engine::FramePrediction> shared;
    for (std::size_t i = begin; i < end; ++i) {
      anchors.push_back(KeyframeStore::anchor(*stored[i]));
      shared.push_back(onHalfGrid(prediction.frames[i]));
    }
    try {
      *report = aligner.align(anchors, shared);
    } catch (const Error& e) {
      report->ok = false;
      report->reason = e.what();
    }
    return report->ok;
  };
  if (!alignSide(0, side_a.size(), &event->side_a)) {
    event->reason = "loop window to the revisited side: " + event->side_a.reason;
    return std::nullopt;
  }
  const auto anchor_a = std::find_if(anchors.begin(), anchors.end(), [&](const auto& anchor) {
    return anchor.keyframe_id == keyframe_a;
  });
  const double depth = anchor_a == anchors.end() ? 0.0 : medianDepth(anchor_a->depth);
  if (!alignSide(side_a.size(), frames.size(), &event->side_b)) {
    event->reason = "loop window to the current side: " + event->side_b.reason;
    return std::nullopt;
  }

  const StoredKeyframe& a = *store_.find(keyframe_a);
  const StoredKeyframe& b = *store_.find(keyframe_b);
  const geometry::Sim3 S_W_a = geometry::Sim3::fromIsometry(a.T_W_C);
  const geometry::Sim3 S_W_b = geometry::Sim3::fromIsometry(b.T_W_C);
  // Where side A's alignment puts what side B's places at S_W_b.
  const geometry::Sim3 S_WA_WB = event->side_a.S_W_L * event->side_b.S_W_L.inverse();
  event->drift_m = (S_WA_WB.apply(S_W_b.t) - S_W_b.t).norm();
  event->drift_deg = angleDeg(S_WA_WB.R);

  const geometry::Sim3 S_a_b = S_W_a.inverse() * S_WA_WB * S_W_b;
  const double path = path_length_[keyframe_b] - path_length_[keyframe_a];
  const double max_drift =
      config_.max_drift_per_path * path + config_.min_drift_floor_depth * depth;
  std::ostringstream why;
  if (!(depth > 0.0)) {
    why << "the revisited keyframe has no valid depth";
  } else if (S_a_b.t.norm() > config_.max_baseline_depth * depth) {
    why << "not the same place: the views are " << S_a_b.t.norm() << " apart, "
        << S_a_b.t.norm() / depth << " of the scene depth (max " << config_.max_baseline_depth
        << ")";
  } else if (event->drift_deg > config_.max_drift_deg) {
    why << "implausible drift: " << event->drift_deg << " deg (max " << config_.max_drift_deg
        << ")";
  } else if (event->drift_m > max_drift) {
    why << "implausible drift: " << event->drift_m << " over a path of " << path << " (max "
        << max_drift << ")";
  } else if (std::max(event->side_a.pose_rotation_deg, event->side_b.pose_rotation_deg) >
             config_.max_side_rotation_deg) {
    why << "the loop window disagrees with its sides' poses by "
        << std::max(event->side_a.pose_rotation_deg, event->side_b.pose_rotation_deg)
        << " deg (max " << config_.max_side_rotation_deg << ")";
  } else if (const double view_deg = std::acos(std::clamp(S_a_b.R(2, 2), -1.0, 1.0)) * kRadToDeg;
             view_deg > config_.revisit.max_view_angle_deg) {
    why << "the views turn " << view_deg << " deg apart (max " << config_.revisit.max_view_angle_deg
        << ")";
  } else {
    const stream::AnchorFrame depth_a = KeyframeStore::anchor(a);
    const stream::AnchorFrame depth_b = KeyframeStore::anchor(b);
    const DepthAgreement agreement =
        measureDepthAgreement(depth_a.depth, depth_a.camera, depth_b.depth, depth_b.camera, S_a_b,
                              config_.depth_agreement);
    event->depth_agreement = agreement.agreeingFraction();
    if (event->depth_agreement < config_.min_depth_agreement) {
      why << "the loop does not put the two keyframes' depth on each other: "
          << event->depth_agreement << " of the covisible depth agrees (" << agreement.covisible
          << " of " << agreement.samples << " covisible; min " << config_.min_depth_agreement
          << ")";
    }
  }
  event->reason = why.str();
  if (!event->reason.empty()) return std::nullopt;
  return S_a_b;
}

void LoopCloser::solve(LoopEvent* event) {
  std::map<std::int64_t, geometry::Sim3> before;
  for (const auto& [id, stamp] : stamps_) before[id] = graph_->pose(id);
  const PoseGraphReport report = graph_->optimise();
  event->optimise_ms += report.time_ms;
  event->correction_m = 0.0;
  event->correction_deg = 0.0;
  for (const auto& [id, pose] : before) {
    const geometry::Sim3 after = graph_->pose(id);
    event->correction_m = std::max(event->correction_m, (after.t - pose.t).norm());
    event->correction_deg = std::max(event->correction_deg, angleDeg(after.R * pose.R.transpose()));
  }
}

std::optional<Eigen::Isometry3d> LoopCloser::correctedPose(std::int64_t keyframe_id) const {
  if (!graph_->hasNode(keyframe_id)) return std::nullopt;
  return toPose(graph_->pose(keyframe_id));
}

geometry::Sim3 LoopCloser::correction(std::int64_t keyframe_id) const {
  if (!graph_->hasNode(keyframe_id)) return geometry::Sim3::identity();
  return graph_->correction(keyframe_id);
}

geometry::Sim3 LoopCloser::latestCorrection() const {
  return previous_keyframe_ ? correction(*previous_keyframe_) : geometry::Sim3::identity();
}

std::map<std::int64_t, Eigen::Isometry3d> LoopCloser::correctedPoses() const {
  std::map<std::int64_t, Eigen::Isometry3d> poses;
  for (const auto& [id, stamp] : stamps_) poses[id] = toPose(graph_->pose(id));
  return poses;
}

std::int64_t LoopCloser::stampOf(std::int64_t keyframe_id) const {
  const auto it = stamps_.find(keyframe_id);
  return it == stamps_.end() ? -1 : it->second;
}

}  // namespace carve::loop
