#include "carve_ros/core/loop/map_builder.h"

#include <chrono>
#include <utility>

#include "carve_ros/core/common/error.h"

namespace carve::loop {

std::string MapBuilderConfig::validate() const {
  if (max_keyframes == 0) return "max_keyframes must be > 0";
  if (loop_closure) {
    const std::string why = loop.validate();
    if (!why.empty()) return "loop: " + why;
  }
  if (relevel) {
    const std::string why = level.validate();
    if (!why.empty()) return "level: " + why;
  }
  return "";
}

MapBuilder::MapBuilder(const Config& config, stream::WindowEngine& engine)
    : config_(config), engine_(engine), anchor_(config.alignment) {
  const std::string why = config_.validate();
  if (!why.empty()) throw Error("MapBuilder config: " + why);
}

MapBuilder::~MapBuilder() = default;

void MapBuilder::reset() {
  anchor_.reset();
  if (loop_) loop_->reset();
  if (level_) level_->reset();
  S_latest_ = geometry::Sim3::identity();
  chains_.clear();
  records_.clear();
}

void MapBuilder::startChain() {
  chains_.emplace_back();
  // A new map frame: its up is fixed anew by the anchor, its past has no corrections yet.
  S_latest_ = geometry::Sim3::identity();
  if (level_) level_->reset();
}

bool MapBuilder::anchor(const stream::WindowResult& window,
                        const std::optional<Eigen::Isometry3d>& T_odom_first_camera,
                        const std::optional<Eigen::Vector3d>& up_in_first_camera) {
  if (anchor_.anchored() && !window.first_in_chain) return false;
  anchor_.observe(window, T_odom_first_camera, up_in_first_camera);
  if (!anchor_.anchored()) return false;
  startChain();
  chains_.back().T_map_chain = anchor_.T_map_chain();
  return true;
}

Eigen::Isometry3d MapBuilder::Chain::levelled() const {
  Eigen::Isometry3d R = Eigen::Isometry3d::Identity();
  R.linear() = R_level;
  return R * T_map_chain;
}

Eigen::Isometry3d MapBuilder::mapPose(const stream::FrameOutput& frame) const {
  Eigen::Isometry3d R = Eigen::Isometry3d::Identity();
  R.linear() = levelRotation();
  return R * anchor_.T_map_chain() * S_latest_.applyToPose(frame.T_W_C);
}

Eigen::Isometry3d MapBuilder::chainPose(const Record& record) const {
  if (loop_) {
    if (const auto corrected = loop_->correctedPose(record.keyframe_id)) return *corrected;
  }
  return record.T_W_C_published;
}

Eigen::Isometry3d MapBuilder::mapPoseOf(const Record& record) const {
  return chains_[record.chain].levelled() * chainPose(record);
}

std::vector<MapKeyframe> MapBuilder::keyframes() const {
  std::vector<MapKeyframe> out;
  out.reserve(records_.size());
  for (const Record& r : records_) out.push_back({r.keyframe_id, r.stamp_ns, mapPoseOf(r)});
  return out;
}

bool MapBuilder::levelling() const {
  return config_.relevel && anchor_.anchored() &&
         anchor_.mode() == stream::MapAlignment::kGravity && anchor_.upSource() != "imu";
}

MapBuilder::Update MapBuilder::addWindow(const stream::WindowResult& window) {
  Update update;
  if (window.rejected || window.frames.empty()) return update;
  if (chains_.empty()) startChain();  // published without anchor(): the chain frame is the map
  for (const stream::FrameOutput& f : window.frames) {
    records_.push_back(
        {f.keyframe_id, f.stamp_ns, chains_.size() - 1, S_latest_.applyToPose(f.T_W_C)});
    if (records_.size() > config_.max_keyframes) records_.pop_front();
  }
  closeLoops(window, &update);
  level(window, &update);
  return update;
}

void MapBuilder::closeLoops(const stream::WindowResult& window, Update* update) {
  if (!config_.loop_closure) return;
  if (!loop_) {
    std::optional<geometry::PinholeCamera> camera;
    if (config_.use_calibration) camera = window.frames.front().source.calibration;
    loop_ = std::make_unique<LoopCloser>(config_.loop, engine_, camera);
  }
  const std::uint64_t skipped = loop_->stats().out_of_order;
  update->loops = loop_->addWindow(window);
  update->keyframes_skipped = loop_->stats().out_of_order - skipped;
  S_latest_ = loop_->latestCorrection();
  bool any = false;
  for (const LoopEvent& e : update->loops) any = any || e.accepted;
  if (!any) return;
  // Every accepted loop gets its correction, all with the poses after the last solve.
  const Eigen::Isometry3d T_map_chain = chains_.back().levelled();
  std::vector<MapKeyframe> moved;
  for (const auto& [id, T_W_C] : loop_->correctedPoses()) {
    moved.push_back({id, loop_->stampOf(id), T_map_chain * T_W_C});
    // The up estimate follows the corrected poses.
    if (level_) level_->updatePose(id, moved.back().T_map_C);
  }
  for (const LoopEvent& e : update->loops) {
    if (!e.accepted) continue;
    MapCorrectionEvent c;
    c.kind = MapCorrectionEvent::Kind::kLoop;
    c.loop = e;
    c.keyframes = moved;
    update->corrections.push_back(std::move(c));
  }
}

void MapBuilder::level(const stream::WindowResult& window, Update* update) {
  if (!levelling()) return;
  if (!level_) level_ = std::make_unique<geometry::UpEstimator>(config_.level);
  const auto start = std::chrono::steady_clock::now();
  const std::size_t first = records_.size() - std::min(records_.size(), window.frames.size());
  for (std::size_t i = 0; i < window.frames.size() && first + i < records_.size(); ++i) {
    const stream::FrameOutput& f = window.frames[i];
    level_->addKeyframe(f.keyframe_id, f.depth, f.confidence, f.camera,
                        mapPoseOf(records_[first + i]));
  }
  const std::optional<Eigen::Matrix3d> R = level_->proposeRelevel();
  if (!R) return;
  const geometry::UpEstimate estimate = level_->estimate();
  Chain& chain = chains_.back();
  chain.R_level = *R * chain.R_level;
  level_->applyCorrection(*R);
  MapCorrectionEvent c;
  c.kind = MapCorrectionEvent::Kind::kLevel;
  c.level_deg = estimate.angle_to_current_deg;
  c.supporting_keyframes = estimate.supporting_keyframes;
  c.level_keyframes = estimate.keyframes;
  for (const Record& r : records_) {
    if (r.chain + 1 == chains_.size())
      c.keyframes.push_back({r.keyframe_id, r.stamp_ns, mapPoseOf(r)});
  }
  c.level_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  update->corrections.push_back(std::move(c));
}

}  // namespace carve::loop
