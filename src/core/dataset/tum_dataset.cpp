#include "carve_ros/core/dataset/tum_dataset.h"

#include <algorithm>
#include <fstream>
#include <sstream>

#include "carve_ros/core/common/error.h"
#include "internal/dataset_io.h"

namespace carve::dataset {
namespace {

// Non-comment lines of a TUM list file, split into whitespace-separated fields.
std::vector<std::vector<std::string>> readTumList(const std::filesystem::path& file,
                                                  std::size_t min_fields) {
  std::ifstream in(file);
  if (!in) throw Error("tum: cannot open " + file.string());
  std::vector<std::vector<std::string>> rows;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream fields(line);
    std::vector<std::string> row;
    for (std::string field; fields >> field;) row.push_back(field);
    if (row.size() < min_fields) {
      throw Error("tum: " + file.string() + " line " + std::to_string(number) + ": expected " +
                  std::to_string(min_fields) + " fields, got " + std::to_string(row.size()));
    }
    rows.push_back(row);
  }
  return rows;
}

double parseNumber(const std::string& text, const std::filesystem::path& file) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || *end != '\0') {
    throw Error("tum: " + file.string() + ": expected a number, got '" + text + "'");
  }
  return value;
}

}  // namespace

geometry::PinholeCamera tumCameraPreset(const std::string& name) {
  if (name == "default") return {525.0, 525.0, 319.5, 239.5, 640, 480};
  if (name == "fr1") return {517.3, 516.5, 318.6, 255.3, 640, 480};
  if (name == "fr2") return {520.9, 521.0, 325.1, 249.7, 640, 480};
  if (name == "fr3") return {535.4, 539.2, 320.1, 247.6, 640, 480};
  throw Error("tum: unknown intrinsics preset '" + name + "' (valid: default, fr1, fr2, fr3)");
}

std::string TumDataset::Config::validate() const {
  if (!(max_dt_s >= 0.0)) return "max_dt_s must be >= 0";
  if (!(depth_units_per_m > 0.0)) return "depth_units_per_m must be > 0";
  if (!(camera.fx > 0.0) || !(camera.fy > 0.0)) return "intrinsics fx, fy must be > 0";
  return {};
}

TumDataset::TumDataset(const Config& config) : config_(config) {
  if (const auto error = config_.validate(); !error.empty()) {
    throw Error("tum:" + config_.directory.string() + ": " + error);
  }
  const auto& dir = config_.directory;
  if (!std::filesystem::is_directory(dir)) {
    throw Error("tum: " + dir.string() + " is not a directory");
  }
  const auto rgb_file = dir / "rgb.txt";
  for (const auto& row : readTumList(rgb_file, 2)) {
    Entry entry;
    entry.stamp_ns = internal::secondsToNs(parseNumber(row[0], rgb_file));
    entry.rgb = dir / row[1];
    entries_.push_back(entry);
  }
  std::stable_sort(entries_.begin(), entries_.end(),
                   [](const Entry& a, const Entry& b) { return a.stamp_ns < b.stamp_ns; });
  if (entries_.empty()) throw Error("tum: no frames listed in " + rgb_file.string());
  const auto max_dt_ns = internal::secondsToNs(config_.max_dt_s);

  const auto depth_file = dir / "depth.txt";
  if (std::filesystem::exists(depth_file)) {
    std::vector<std::pair<std::int64_t, std::string>> depth;
    for (const auto& row : readTumList(depth_file, 2)) {
      depth.emplace_back(internal::secondsToNs(parseNumber(row[0], depth_file)), row[1]);
    }
    std::stable_sort(depth.begin(), depth.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<std::int64_t> stamps;
    for (const auto& d : depth) stamps.push_back(d.first);
    for (auto& entry : entries_) {
      if (const auto k = internal::nearestStamp(stamps, entry.stamp_ns, max_dt_ns)) {
        entry.depth = dir / depth[*k].second;
      }
    }
  }

  const auto gt_file = dir / "groundtruth.txt";
  if (std::filesystem::exists(gt_file)) {
    std::vector<std::pair<std::int64_t, Eigen::Isometry3d>> poses;
    for (const auto& row : readTumList(gt_file, 8)) {
      double v[8];
      for (int i = 0; i < 8; ++i) v[i] = parseNumber(row[i], gt_file);
      Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);  // file order qx qy qz qw
      if (!(q.norm() > 1e-9)) throw Error("tum: " + gt_file.string() + ": zero quaternion");
      Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
      T_W_C.linear() = q.normalized().toRotationMatrix();
      T_W_C.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
      poses.emplace_back(internal::secondsToNs(v[0]), T_W_C);
    }
    std::stable_sort(poses.begin(), poses.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<std::int64_t> stamps;
    for (const auto& p : poses) stamps.push_back(p.first);
    for (auto& entry : entries_) {
      if (const auto k = internal::nearestStamp(stamps, entry.stamp_ns, max_dt_ns)) {
        entry.T_W_C = poses[*k].second;
      }
    }
  }

  const auto calibration = dir / "calibration.txt";
  camera_ = config_.camera;
  if (std::filesystem::exists(calibration)) {
    const auto file_camera = internal::readIntrinsicsFile(calibration);
    camera_.fx = file_camera.fx;
    camera_.fy = file_camera.fy;
    camera_.cx = file_camera.cx;
    camera_.cy = file_camera.cy;
  }
}

Frame TumDataset::frame(std::size_t index) const {
  if (index >= entries_.size()) {
    throw Error("tum: frame " + std::to_string(index) + " out of range (size " +
                std::to_string(entries_.size()) + ")");
  }
  const Entry& entry = entries_[index];
  Frame frame;
  frame.index = static_cast<std::int64_t>(index);
  frame.stamp_ns = entry.stamp_ns;
  frame.name = entry.rgb.filename().string();
  frame.rgb = internal::readRgb(entry.rgb);
  if (entry.depth) {
    frame.ground_truth.depth_m =
        internal::readDepthPng(*entry.depth, config_.depth_units_per_m, false);
  }
  frame.ground_truth.T_W_C = entry.T_W_C;
  auto camera = camera_;
  camera.width = frame.rgb.cols;
  camera.height = frame.rgb.rows;
  frame.ground_truth.camera = camera;
  return frame;
}

std::string TumDataset::description() const {
  return "tum:" + config_.directory.string() + " (" + std::to_string(entries_.size()) + " frames)";
}

}  // namespace carve::dataset
