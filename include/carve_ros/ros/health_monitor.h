#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>

#include <diagnostic_updater/DiagnosticStatusWrapper.h>
#include <ros/time.h>

#include "carve_ros/core/geometry/pinhole_camera.h"
#include "carve_ros/core/stream/pipeline.h"

namespace carve_ros {

// Collects what CarveNodelet's threads observe and turns it into one diagnostic status:
// input and keyframe rates, window latency, drops, alignment health, scale in force, and the
// problems a user must see (no images, TF missing, bad input, a fatal configuration error).
class HealthMonitor {
 public:
  explicit HealthMonitor(double image_timeout_s) : image_timeout_s_(image_timeout_s) {}

  void setFatal(const std::string& message);
  void setInputTopic(const std::string& topic);
  void setPaused(bool paused);
  void setCalibratedCamera(const carve::geometry::PinholeCamera& camera);
  // A standing problem with the camera's calibration (distortion used raw); empty clears it.
  void setCameraWarning(const std::string& warning);

  void noteImage();
  void noteDropped();
  // A message dropped at the boundary: counted per topic, the reason shown (topic, field, what
  // was expected).
  void noteBadInput(const std::string& topic, const std::string& reason);
  // An exception caught at a callback or worker boundary (the nodelet carried on).
  void noteError(const std::string& what);
  void noteTfMissing(const std::string& message);
  // Images the approximate-time pairing has not matched with metric depth so far.
  void notePairing(std::uint64_t unpaired, const std::string& depth_topic, double tolerance_s);
  void noteReset(const std::string& reason);
  void noteWindow(const carve::stream::WindowResult& window, double publish_ms,
                  const carve::stream::PipelineStats& stats);
  // Loop closure: "on", "off" or why it is unavailable.
  void setLoopClosure(const std::string& state);
  // One loop window's outcome: accepted with its correction (map units, degrees) and solve time,
  // or rejected with its reason.
  void noteLoop(bool accepted, double correction_m, double correction_deg, double optimise_ms,
                const std::string& reason);
  // Keyframes kept out of the loop closer: their stamp was not after the previous one.
  void noteLoopSkipped(std::uint64_t keyframes);
  // An exception from the loop closer (that window went out uncorrected by it).
  void noteLoopError(const std::string& what);
  // A re-levelling of the map by this angle.
  void noteLevel(double angle_deg);

  void report(diagnostic_updater::DiagnosticStatusWrapper& status);

 private:
  const double image_timeout_s_;
  std::mutex mutex_;
  std::string fatal_;
  std::string camera_warning_;
  bool calibrated_outputs_ = false;  // the last window used the calibration
  double focal_error_ = 0.0;         // the network's fx vs the calibration, relative
  std::string input_topic_;
  bool paused_ = false;
  std::optional<carve::geometry::PinholeCamera> calibrated_;
  std::optional<carve::geometry::PinholeCamera> estimated_;

  std::uint64_t images_ = 0, images_at_report_ = 0;
  std::uint64_t keyframes_ = 0, keyframes_at_report_ = 0;
  std::uint64_t dropped_ = 0, bad_inputs_ = 0, resets_ = 0, errors_ = 0, recoveries_ = 0;
  std::uint64_t unpaired_ = 0;
  std::string depth_topic_, last_error_, last_reset_reason_, last_segment_reason_;
  double pairing_tolerance_s_ = 0.0;
  std::uint32_t segment_ = 0;
  std::map<std::string, std::uint64_t> bad_inputs_by_topic_;
  std::uint64_t windows_ = 0, windows_rejected_ = 0, frames_output_ = 0;
  ros::WallTime last_image_wall_, last_report_wall_ = ros::WallTime::now();
  ros::WallTime last_tf_missing_wall_, last_bad_input_wall_;
  std::string last_bad_input_, last_tf_missing_, last_reject_reason_, engine_name_;
  double last_inference_ms_ = 0.0, last_pipeline_ms_ = 0.0, last_publish_ms_ = 0.0;
  double last_residual_ = 0.0;
  int last_inliers_ = 0;
  bool last_rejected_ = false;
  carve::stream::ScaleEstimate scale_;
  std::string loop_closure_ = "off", last_loop_reject_, last_loop_error_;
  std::uint64_t loops_accepted_ = 0, loops_rejected_ = 0, loop_errors_ = 0, loop_skipped_ = 0;
  double last_loop_m_ = 0.0, last_loop_deg_ = 0.0, last_loop_optimise_ms_ = 0.0;
  std::uint64_t levels_ = 0;
  double last_level_deg_ = 0.0;
};

}  // namespace carve_ros
