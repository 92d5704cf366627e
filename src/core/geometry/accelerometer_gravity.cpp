#include "carve_ros/core/geometry/accelerometer_gravity.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {
namespace {

// The ring buffer stays within this many samples whatever the config says (48 MB).
constexpr double kMaxCapacity = 1e6;

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}

}  // namespace

std::string AccelerometerGravityConfig::validate() const {
  if (!(history_s > 0.0) || !(max_rate_hz > 0.0) || !std::isfinite(history_s * max_rate_hz) ||
      history_s * max_rate_hz < 1.0 || history_s * max_rate_hz > kMaxCapacity) {
    return "history_s * max_rate_hz = " + number(history_s * max_rate_hz) +
           " samples, expected 1 .. " + number(kMaxCapacity) + " (history_s " + number(history_s) +
           ", max_rate_hz " + number(max_rate_hz) + ")";
  }
  if (min_samples < 1) return "min_samples " + std::to_string(min_samples) + ", expected >= 1";
  if (!(min_magnitude_mps2 > 0.0) || !(max_magnitude_mps2 > min_magnitude_mps2) ||
      !std::isfinite(max_magnitude_mps2)) {
    return "min_magnitude_mps2 " + number(min_magnitude_mps2) + " / max_magnitude_mps2 " +
           number(max_magnitude_mps2) + ", expected 0 < min < max";
  }
  if (!(max_spread_mps2 > 0.0)) {
    return "max_spread_mps2 " + number(max_spread_mps2) + ", expected > 0";
  }
  return {};
}

AccelerometerGravity::AccelerometerGravity(const Config& config) : config_(config) {
  if (const std::string problem = config_.validate(); !problem.empty()) {
    throw Error("AccelerometerGravityConfig: " + problem);
  }
  samples_.resize(static_cast<std::size_t>(std::ceil(config_.history_s * config_.max_rate_hz)));
}

void AccelerometerGravity::addSample(std::int64_t stamp_ns, const Eigen::Vector3d& f_C) {
  if (!f_C.allFinite()) {
    throw Error("accelerometer sample at " + std::to_string(stamp_ns) +
                " ns: expected finite specific force, got (" + number(f_C.x()) + ", " +
                number(f_C.y()) + ", " + number(f_C.z()) + ")");
  }
  samples_[next_] = Sample{stamp_ns, f_C};
  next_ = (next_ + 1) % samples_.size();
  count_ = std::min(count_ + 1, samples_.size());
}

std::optional<Eigen::Vector3d> AccelerometerGravity::upInCamera(std::int64_t from_ns,
                                                                std::int64_t to_ns) const {
  return estimate(from_ns, to_ns).up;
}

GravityEstimate AccelerometerGravity::estimate(std::int64_t from_ns, std::int64_t to_ns) const {
  if (from_ns > to_ns) {
    throw Error("accelerometer interval [" + std::to_string(from_ns) + ", " +
                std::to_string(to_ns) + "] ns: expected from <= to");
  }
  std::vector<Eigen::Vector3d> used;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < count_; ++i) {
    const Sample& s = samples_[i];
    if (s.stamp_ns < from_ns || s.stamp_ns > to_ns) continue;
    used.push_back(s.f);
    sum += s.f;
  }
  return judge(sum, used);
}

GravityEstimate AccelerometerGravity::estimateInFrame(
    const std::vector<StampedRotation>& R_F_C) const {
  if (R_F_C.size() < 2) {
    throw Error("accelerometer up in a frame: " + std::to_string(R_F_C.size()) +
                " camera rotations, expected >= 2 spanning the interval");
  }
  for (std::size_t k = 1; k < R_F_C.size(); ++k) {
    if (R_F_C[k].stamp_ns < R_F_C[k - 1].stamp_ns) {
      throw Error("accelerometer up in a frame: camera rotation " + std::to_string(k) +
                  " is stamped before the one preceding it, expected sorted stamps");
    }
  }
  std::vector<Eigen::Vector3d> used;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < count_; ++i) {
    const Sample& s = samples_[i];
    if (s.stamp_ns < R_F_C.front().stamp_ns || s.stamp_ns > R_F_C.back().stamp_ns) continue;
    // The bracketing rotations: first entry stamped >= the sample, and the one before it.
    const auto after =
        std::lower_bound(R_F_C.begin(), R_F_C.end(), s.stamp_ns,
                         [](const StampedRotation& r, std::int64_t t) { return r.stamp_ns < t; });
    const auto before = after == R_F_C.begin() ? after : after - 1;
    const double span = static_cast<double>(after->stamp_ns - before->stamp_ns);
    const double t = span > 0.0 ? static_cast<double>(s.stamp_ns - before->stamp_ns) / span : 0.0;
    const Eigen::Vector3d f_F = before->R_F_C.slerp(t, after->R_F_C).normalized() * s.f;
    used.push_back(f_F);
    sum += f_F;
  }
  return judge(sum, used);
}

GravityEstimate AccelerometerGravity::judge(const Eigen::Vector3d& sum,
                                            const std::vector<Eigen::Vector3d>& used) const {
  GravityEstimate e;
  e.samples = static_cast<int>(used.size());
  if (e.samples < config_.min_samples) {
    e.problem = std::to_string(e.samples) + " accelerometer samples in the interval, expected >= " +
                std::to_string(config_.min_samples);
    return e;
  }
  const Eigen::Vector3d mean = sum / static_cast<double>(used.size());
  double squared = 0.0;
  for (const auto& f : used) squared += (f - mean).squaredNorm();
  e.mean_magnitude_mps2 = mean.norm();
  e.spread_mps2 = std::sqrt(squared / static_cast<double>(used.size()));
  if (e.mean_magnitude_mps2 < config_.min_magnitude_mps2 ||
      e.mean_magnitude_mps2 > config_.max_magnitude_mps2) {
    e.problem = "mean specific force " + number(e.mean_magnitude_mps2) +
                " m/s^2, expected gravity within [" + number(config_.min_magnitude_mps2) + ", " +
                number(config_.max_magnitude_mps2) + "]";
    return e;
  }
  if (e.spread_mps2 > config_.max_spread_mps2) {
    e.problem = "accelerometer spread " + number(e.spread_mps2) + " m/s^2 RMS above " +
                number(config_.max_spread_mps2) + ": the camera was accelerating hard";
    return e;
  }
  e.up = mean / e.mean_magnitude_mps2;
  return e;
}

}  // namespace carve::geometry
