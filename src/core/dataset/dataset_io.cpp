#include "internal/dataset_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::dataset::internal {

cv::Mat readRgb(const std::filesystem::path& file) {
  cv::Mat bgr = cv::imread(file.string(), cv::IMREAD_COLOR);
  if (bgr.empty()) throw Error("cannot read image " + file.string());
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

cv::Mat readDepthPng(const std::filesystem::path& file, double units_per_m, bool max_is_invalid) {
  cv::Mat raw = cv::imread(file.string(), cv::IMREAD_ANYDEPTH);
  if (raw.empty()) throw Error("cannot read depth image " + file.string());
  if (raw.type() != CV_16UC1) {
    throw Error("depth image " + file.string() + ": expected 16-bit single channel, got type " +
                std::to_string(raw.type()));
  }
  cv::Mat depth(raw.size(), CV_32FC1);
  for (int y = 0; y < raw.rows; ++y) {
    const auto* in = raw.ptr<std::uint16_t>(y);
    auto* out = depth.ptr<float>(y);
    for (int x = 0; x < raw.cols; ++x) {
      const bool invalid = in[x] == 0 || (max_is_invalid && in[x] == 65535);
      out[x] = invalid ? 0.0f : static_cast<float>(in[x] / units_per_m);
    }
  }
  return depth;
}

std::vector<double> readNumbers(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw Error("cannot open " + file.string());
  std::vector<double> values;
  std::string token;
  while (in >> token) {
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0')
      throw Error(file.string() + ": expected numbers, got '" + token + "'");
    values.push_back(value);
  }
  return values;
}

geometry::PinholeCamera readIntrinsicsFile(const std::filesystem::path& file) {
  const auto v = readNumbers(file);
  geometry::PinholeCamera camera;
  // A K matrix has last row (0, 0, 1) and a zero below fx; "fx fy cx cy d0..d4" has 9 too.
  const bool is_matrix = v.size() == 9 && v[3] == 0.0 && v[6] == 0.0 && v[7] == 0.0 && v[8] == 1.0;
  if (is_matrix) {
    camera.fx = v[0];
    camera.cx = v[2];
    camera.fy = v[4];
    camera.cy = v[5];
  } else if (v.size() >= 4) {
    camera.fx = v[0];
    camera.fy = v[1];
    camera.cx = v[2];
    camera.cy = v[3];
  } else {
    throw Error(file.string() + ": expected a 3x3 K matrix or 'fx fy cx cy', got " +
                std::to_string(v.size()) + " numbers");
  }
  if (!(camera.fx > 0.0) || !(camera.fy > 0.0)) {
    throw Error(file.string() + ": focal lengths must be positive");
  }
  return camera;
}

std::optional<Eigen::Isometry3d> readPoseMatrix(const std::filesystem::path& file) {
  const auto v = readNumbers(file);
  if (v.size() != 16) {
    throw Error(file.string() + ": expected a 4x4 matrix (16 numbers), got " +
                std::to_string(v.size()));
  }
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = v[i];
  if (!m.allFinite()) return std::nullopt;
  // Re-orthonormalise: the files carry ~7 significant digits.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m.topLeftCorner<3, 3>(),
                                        Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = svd.matrixU() * svd.matrixV().transpose();
  pose.translation() = m.topRightCorner<3, 1>();
  return pose;
}

std::int64_t secondsToNs(double seconds) { return std::llround(seconds * 1e9); }

std::optional<std::size_t> nearestStamp(const std::vector<std::int64_t>& stamps_ns,
                                        std::int64_t t_ns, std::int64_t max_dt_ns) {
  if (stamps_ns.empty()) return std::nullopt;
  const auto it = std::lower_bound(stamps_ns.begin(), stamps_ns.end(), t_ns);
  std::size_t best = it == stamps_ns.end() ? stamps_ns.size() - 1 : it - stamps_ns.begin();
  if (best > 0 && std::llabs(stamps_ns[best - 1] - t_ns) <= std::llabs(stamps_ns[best] - t_ns)) {
    --best;
  }
  if (std::llabs(stamps_ns[best] - t_ns) > max_dt_ns) return std::nullopt;
  return best;
}

bool hasImageExtension(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

}  // namespace carve::dataset::internal
