#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace carve::geometry {

// Up (against gravity) from an accelerometer, for the map frame (map_alignment: gravity).
//
// Sign: an accelerometer measures specific force, f = a - g. At rest a = 0, so f = -g: it points
// UP, +9.81 m/s^2 along the up axis (sensor_msgs/Imu linear_acceleration, REP 145: a z-up IMU at
// rest reads z = +9.81). Up is therefore the normalised mean of the samples, not its negation.
// Over an interval the camera's own acceleration averages to (v_end - v_start) / duration, which
// is small for a hand-held or robot camera over a second or more; the checks below refuse the
// intervals where it is not.
struct AccelerometerGravityConfig {
  // History kept: a ring buffer of history_s * max_rate_hz samples (30 s at 1 kHz = 30000
  // samples, 1.2 MB); a faster IMU keeps a proportionally shorter history.
  double history_s = 30.0;
  double max_rate_hz = 1000.0;
  // An interval needs at least this many samples (0.1 s of a 100 Hz IMU).
  int min_samples = 10;
  // |mean| must be within [min, max] m/s^2 (g = 9.81 +- 1): outside, the camera was accelerating
  // along gravity (a lift, a fall), the IMU is not in m/s^2 (some drivers publish g), or its
  // samples were not rotated/scaled as documented.
  double min_magnitude_mps2 = 8.8;
  double max_magnitude_mps2 = 10.8;
  // RMS distance of the samples from their mean (m/s^2) above which the camera is taken to have
  // been accelerating hard (shaken, bumped, a fast turn): a careful hand-held camera is ~0.3-1,
  // walking ~1-2, a vibrating robot mount 1-2; IMU noise itself is ~0.02-0.1.
  double max_spread_mps2 = 2.5;

  std::string validate() const;  // empty when valid, else which field and why
};

// One interval's estimate, with what it was judged on (for diagnostics).
struct GravityEstimate {
  std::optional<Eigen::Vector3d> up;  // unit, set when the interval passed every check
  int samples = 0;                    // samples in the interval
  double mean_magnitude_mps2 = 0.0;   // |mean specific force|
  double spread_mps2 = 0.0;           // RMS |sample - mean|
  std::string problem;                // why `up` is not set, empty when it is
};

// A camera orientation at a stamp (R_F_C: camera axes into a fixed frame F), for averaging
// samples taken while the camera turned.
struct StampedRotation {
  std::int64_t stamp_ns = 0;
  Eigen::Quaterniond R_F_C = Eigen::Quaterniond::Identity();
};

class AccelerometerGravity {
 public:
  using Config = AccelerometerGravityConfig;
  // Throws carve::Error when config.validate() fails.
  explicit AccelerometerGravity(const Config& config = Config());

  // One accelerometer sample: specific force in m/s^2, already rotated into the camera's optical
  // frame by the caller (TF from the IMU frame), stamped in ns. Samples may arrive in any order;
  // the oldest is dropped once the buffer is full. Throws carve::Error for a non-finite sample
  // (the buffer is unchanged).
  void addSample(std::int64_t stamp_ns, const Eigen::Vector3d& specific_force_C);

  // Up in the camera frame from the samples stamped in [from_ns, to_ns] (inclusive), averaged as
  // they are: meant for an interval over which the camera barely turns (e.g. +-0.5 s around one
  // frame). nullopt when the interval fails a check (see estimate() for why).
  std::optional<Eigen::Vector3d> upInCamera(std::int64_t from_ns, std::int64_t to_ns) const;
  // The same with its diagnostics. Throws carve::Error when from_ns > to_ns.
  GravityEstimate estimate(std::int64_t from_ns, std::int64_t to_ns) const;

  // Up in frame F over the span of `R_F_C` (sorted by stamp, >= 2 entries, e.g. a window's
  // camera rotations relative to its first frame): each sample is rotated into F by the camera
  // rotation at its stamp (slerp between the bracketing entries) before averaging, so a camera
  // that turns during the span does not blur up. The samples may as well be in the IMU's own
  // frame S when the entries are R_F_S (= R_F_C * R_C_S). Same checks as estimate(). Throws
  // carve::Error
  // when `R_F_C` has fewer than 2 entries or is not sorted.
  GravityEstimate estimateInFrame(const std::vector<StampedRotation>& R_F_C) const;

  std::size_t size() const { return count_; }
  std::size_t capacity() const { return samples_.size(); }
  void clear() { count_ = next_ = 0; }  // after a jump back in time or a reset
  const Config& config() const { return config_; }

 private:
  struct Sample {
    std::int64_t stamp_ns = 0;
    Eigen::Vector3d f = Eigen::Vector3d::Zero();
  };
  GravityEstimate judge(const Eigen::Vector3d& sum, const std::vector<Eigen::Vector3d>& used) const;

  const Config config_;
  std::vector<Sample> samples_;  // ring buffer of capacity()
  std::size_t count_ = 0;        // valid samples in it
  std::size_t next_ = 0;         // where the next one goes
};

}  // namespace carve::geometry
