#include "carve_ros/ros/health_monitor.h"

#include <cmath>

namespace carve_ros {
namespace {
constexpr double kRecentProblemS = 5.0;  // a TF / input problem this recent degrades the status
using diagnostic_msgs::DiagnosticStatus;
}  // namespace

void HealthMonitor::setFatal(const std::string& message) {
  std::lock_guard<std::mutex> lock(mutex_);
  fatal_ = message;
}

void HealthMonitor::setInputTopic(const std::string& topic) {
  std::lock_guard<std::mutex> lock(mutex_);
  input_topic_ = topic;
}

void HealthMonitor::setPaused(bool paused) {
  std::lock_guard<std::mutex> lock(mutex_);
  paused_ = paused;
}

void HealthMonitor::setCalibratedCamera(const carve::geometry::PinholeCamera& camera) {
  std::lock_guard<std::mutex> lock(mutex_);
  calibrated_ = camera;
}

void HealthMonitor::setCameraWarning(const std::string& warning) {
  std::lock_guard<std::mutex> lock(mutex_);
  camera_warning_ = warning;
}

void HealthMonitor::noteImage() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++images_;
  last_image_wall_ = ros::WallTime::now();
}

void HealthMonitor::noteDropped() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++dropped_;
}

void HealthMonitor::noteBadInput(const std::string& topic, const std::string& reason) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++bad_inputs_;
  if (bad_inputs_by_topic_.size() < 32) ++bad_inputs_by_topic_[topic];
  last_bad_input_ = topic + ": " + reason;
  last_bad_input_wall_ = ros::WallTime::now();
}

void HealthMonitor::noteError(const std::string& what) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++errors_;
  last_error_ = what;
}

void HealthMonitor::notePairing(std::uint64_t unpaired, const std::string& depth_topic,
                                double tolerance_s) {
  std::lock_guard<std::mutex> lock(mutex_);
  unpaired_ = unpaired;
  depth_topic_ = depth_topic;
  pairing_tolerance_s_ = tolerance_s;
}

void HealthMonitor::noteTfMissing(const std::string& message) {
  std::lock_guard<std::mutex> lock(mutex_);
  last_tf_missing_ = message;
  last_tf_missing_wall_ = ros::WallTime::now();
}

void HealthMonitor::noteReset(const std::string& reason) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++resets_;
  last_reset_reason_ = reason;
}

void HealthMonitor::noteWindow(const carve::stream::WindowResult& window, double publish_ms,
                               const carve::stream::PipelineStats& stats) {
  std::lock_guard<std::mutex> lock(mutex_);
  windows_ = stats.windows;
  windows_rejected_ = stats.windows_rejected;
  keyframes_ = stats.keyframes;
  frames_output_ = stats.frames_output;
  engine_name_ = window.engine_name;
  last_inference_ms_ = window.inference_ms;
  last_pipeline_ms_ = window.alignment_ms + window.output_ms;
  last_publish_ms_ = publish_ms;
  last_rejected_ = window.rejected;
  if (window.rejected) last_reject_reason_ = window.reason;
  last_residual_ = window.alignment.residual;
  last_inliers_ = window.alignment.inliers;
  scale_ = window.scale;
  recoveries_ = stats.recoveries;
  segment_ = static_cast<std::uint32_t>(window.segment);
  if (window.new_segment) last_segment_reason_ = window.segment_reason;
  if (!window.frames.empty()) {
    estimated_ = window.frames.back().camera_original;
    calibrated_outputs_ = window.frames.back().calibrated;
    focal_error_ = window.frames.back().focal_error;
  }
}

void HealthMonitor::setLoopClosure(const std::string& state) {
  std::lock_guard<std::mutex> lock(mutex_);
  loop_closure_ = state;
}

void HealthMonitor::noteLoop(bool accepted, double correction_m, double correction_deg,
                             double optimise_ms, const std::string& reason) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (accepted) {
    ++loops_accepted_;
    last_loop_m_ = correction_m;
    last_loop_deg_ = correction_deg;
    last_loop_optimise_ms_ = optimise_ms;
  } else {
    ++loops_rejected_;
    last_loop_reject_ = reason;
  }
}

void HealthMonitor::noteLoopSkipped(std::uint64_t keyframes) {
  std::lock_guard<std::mutex> lock(mutex_);
  loop_skipped_ += keyframes;
}

void HealthMonitor::noteLoopError(const std::string& what) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++loop_errors_;
  ++errors_;
  last_loop_error_ = what;
  last_error_ = what;
}

void HealthMonitor::noteLevel(double angle_deg) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++levels_;
  last_level_deg_ = angle_deg;
}

void HealthMonitor::report(diagnostic_updater::DiagnosticStatusWrapper& status) {
  std::lock_guard<std::mutex> lock(mutex_);
  const ros::WallTime now = ros::WallTime::now();
  const double elapsed = std::max(1e-3, (now - last_report_wall_).toSec());
  status.add("input topic", input_topic_);
  status.add("engine", engine_name_);
  status.add("images received", images_);
  status.add("input rate (Hz)", (images_ - images_at_report_) / elapsed);
  status.add("keyframes", keyframes_);
  status.add("keyframe rate (Hz)", (keyframes_ - keyframes_at_report_) / elapsed);
  status.add("windows", windows_);
  status.add("windows rejected", windows_rejected_);
  status.add("frames published", frames_output_);
  status.add("frames dropped (engine behind)", dropped_);
  status.add("bad inputs", bad_inputs_);
  for (const auto& [topic, count] : bad_inputs_by_topic_)
    status.add("bad inputs on " + topic, count);
  status.add("errors caught", errors_);
  status.add("resets", resets_);
  status.add("recoveries (chain restarted)", recoveries_);
  status.add("segment", segment_);
  if (!depth_topic_.empty()) {
    status.add(
        "images unpaired within " + std::to_string(pairing_tolerance_s_) + " s on " + depth_topic_,
        unpaired_);
  }
  status.add("window inference (ms)", last_inference_ms_);
  status.add("window alignment + outputs (ms)", last_pipeline_ms_);
  status.add("window publish (ms)", last_publish_ms_);
  status.add("alignment residual", last_residual_);
  status.add("alignment inliers", last_inliers_);
  status.add("scale mode", carve::stream::scaleModeName(scale_.mode));
  status.add("scale", scale_.scale);
  status.add("scale is metric", scale_.metric ? "yes" : "no");
  status.add("loop closure", loop_closure_);
  status.add("loops accepted", loops_accepted_);
  status.add("loops rejected", loops_rejected_);
  status.add("loop closure errors", loop_errors_);
  status.add("keyframes kept out of loop closure (stamp out of order)", loop_skipped_);
  if (loops_accepted_ > 0) {
    status.add("last loop correction (m)", last_loop_m_);
    status.add("last loop correction (deg)", last_loop_deg_);
    status.add("last loop optimisation (ms)", last_loop_optimise_ms_);
  }
  status.add("map re-levels", levels_);
  if (levels_ > 0) status.add("last re-level (deg)", last_level_deg_);
  if (!last_loop_reject_.empty()) status.add("last loop rejected", last_loop_reject_);
  if (!last_loop_error_.empty()) status.add("last loop closure error", last_loop_error_);
  status.add("intrinsics", calibrated_outputs_ ? "calibrated (camera_info)" : "estimated");
  if (calibrated_outputs_) {
    // The outputs use the calibration; the network's own focal length is reported against it.
    status.add("network fx error vs camera_info (%)", 100.0 * focal_error_);
  } else if (calibrated_ && estimated_ && calibrated_->fx > 0 && calibrated_->fy > 0) {
    // Intrinsics from the network vs the calibrated camera, at the source resolution.
    status.add("fx error vs camera_info (%)",
               100.0 * std::abs(estimated_->fx - calibrated_->fx) / calibrated_->fx);
    status.add("fy error vs camera_info (%)",
               100.0 * std::abs(estimated_->fy - calibrated_->fy) / calibrated_->fy);
  }
  if (!camera_warning_.empty()) status.add("camera calibration", camera_warning_);
  if (!last_bad_input_.empty()) status.add("last bad input", last_bad_input_);
  if (!last_reject_reason_.empty()) status.add("last rejected window", last_reject_reason_);
  if (!last_error_.empty()) status.add("last error caught", last_error_);
  if (!last_reset_reason_.empty()) status.add("last reset", last_reset_reason_);
  if (!last_segment_reason_.empty()) status.add("last new segment", last_segment_reason_);
  images_at_report_ = images_;
  keyframes_at_report_ = keyframes_;
  last_report_wall_ = now;

  if (!fatal_.empty()) {
    status.summary(DiagnosticStatus::ERROR, fatal_);
  } else if (paused_) {
    status.summary(DiagnosticStatus::WARN, "paused (call ~resume)");
  } else if (images_ == 0 || (now - last_image_wall_).toSec() > image_timeout_s_) {
    status.summaryf(DiagnosticStatus::WARN, "no image on %s for %.0f s", input_topic_.c_str(),
                    image_timeout_s_);
  } else if (!last_tf_missing_.empty() && (now - last_tf_missing_wall_).toSec() < kRecentProblemS) {
    status.summary(DiagnosticStatus::WARN, "TF missing: " + last_tf_missing_);
  } else if (!last_bad_input_.empty() && (now - last_bad_input_wall_).toSec() < kRecentProblemS) {
    status.summary(DiagnosticStatus::WARN, "dropping input: " + last_bad_input_);
  } else if (last_rejected_) {
    status.summary(DiagnosticStatus::WARN, "last window rejected: " + last_reject_reason_);
  } else if (!camera_warning_.empty()) {
    status.summary(DiagnosticStatus::WARN, camera_warning_);
  } else {
    status.summary(DiagnosticStatus::OK, windows_ > 0 ? "mapping" : "receiving images");
  }
}

}  // namespace carve_ros
