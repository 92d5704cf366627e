#include "carve_ros/core/loop/keyframe_store.h"

#include <cmath>
#include <limits>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::loop {

std::string KeyframeStoreConfig::validate() const {
  std::ostringstream out;
  if (max_keyframes < 2) out << "max_keyframes must be >= 2, got " << max_keyframes << "; ";
  if (jpeg_quality < 1 || jpeg_quality > 100)
    out << "jpeg_quality must be in [1, 100], got " << jpeg_quality << "; ";
  return out.str();
}

KeyframeStore::KeyframeStore(const KeyframeStoreConfig& config) : config_(config) {
  if (const std::string err = config_.validate(); !err.empty())
    throw Error("KeyframeStoreConfig: " + err);
}

cv::Mat resampleToCamera(const cv::Mat& depth, const geometry::PinholeCamera& camera,
                         const geometry::PinholeCamera& target) {
  if (depth.type() != CV_32FC1 || depth.cols != camera.width || depth.rows != camera.height) {
    throw Error("resampleToCamera: expected a CV_32FC1 map of its camera's size " +
                std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  // Both grids are pinholes on one optical axis: u' = fx' (u - cx) / fx + cx' per axis, so
  // one lookup table per axis.
  std::vector<int> us(target.width), vs(target.height);
  for (int u = 0; u < target.width; ++u) {
    us[u] = static_cast<int>(std::lround(camera.cx + (u - target.cx) * camera.fx / target.fx));
  }
  for (int v = 0; v < target.height; ++v) {
    vs[v] = static_cast<int>(std::lround(camera.cy + (v - target.cy) * camera.fy / target.fy));
  }
  cv::Mat out(target.height, target.width, CV_32FC1,
              cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  for (int v = 0; v < target.height; ++v) {
    if (vs[v] < 0 || vs[v] >= depth.rows) continue;
    const float* src = depth.ptr<float>(vs[v]);
    float* dst = out.ptr<float>(v);
    for (int u = 0; u < target.width; ++u) {
      if (us[u] >= 0 && us[u] < depth.cols) dst[u] = src[us[u]];
    }
  }
  return out;
}

cv::Mat halfGrid(const cv::Mat& map) {
  cv::Mat out((map.rows + 1) / 2, (map.cols + 1) / 2, map.type());
  const std::size_t elem = map.elemSize();
  for (int v = 0; v < out.rows; ++v) {
    const std::uint8_t* src = map.ptr<std::uint8_t>(2 * v);
    std::uint8_t* dst = out.ptr<std::uint8_t>(v);
    for (int u = 0; u < out.cols; ++u) std::memcpy(dst + u * elem, src + 2 * u * elem, elem);
  }
  return out;
}

geometry::PinholeCamera halfGridCamera(const geometry::PinholeCamera& network) {
  // Pixel u of the half grid is pixel 2u of the network grid: (2u - cx) / fx = (u - cx/2) / (fx/2).
  return network.scaled(0.5, 0.5, (network.width + 1) / 2, (network.height + 1) / 2);
}

void KeyframeStore::add(const stream::FrameOutput& output, int segment) {
  if (!keyframes_.empty() && output.keyframe_id <= keyframes_.back().keyframe_id) {
    throw Error("KeyframeStore: keyframe " + std::to_string(output.keyframe_id) +
                " is not newer than the last stored one (" +
                std::to_string(keyframes_.back().keyframe_id) + ")");
  }
  const Frame& source = output.source;
  if (source.rgb.empty() || source.rgb.type() != CV_8UC3) {
    throw Error("KeyframeStore: keyframe " + std::to_string(output.keyframe_id) + " (" +
                output.name + ") has no CV_8UC3 input image (FrameOutput::source)");
  }
  if (!output.camera.valid() || !output.camera_network.valid() || output.depth.empty()) {
    throw Error("KeyframeStore: keyframe " + std::to_string(output.keyframe_id) + " (" +
                output.name + ") has no depth or camera");
  }
  StoredKeyframe k;
  k.keyframe_id = output.keyframe_id;
  k.stamp_ns = output.stamp_ns;
  k.segment = segment;
  k.T_W_C = output.T_W_C;
  cv::Mat bgr;
  cv::cvtColor(source.rgb, bgr, cv::COLOR_RGB2BGR);
  cv::imencode(".jpg", bgr, k.jpeg, {cv::IMWRITE_JPEG_QUALITY, config_.jpeg_quality});
  k.meta = source;
  k.meta.rgb = cv::Mat();
  k.meta.ground_truth.depth_m = cv::Mat();
  if (!source.ground_truth.depth_m.empty()) {
    cv::Mat mm = source.ground_truth.depth_m * 1000.0;
    cv::patchNaNs(mm, 0.0);
    mm.convertTo(k.gt_depth_mm, CV_16UC1);  // saturates beyond 65 m
  }
  k.camera_half = halfGridCamera(output.camera_network);
  cv::Mat depth = resampleToCamera(output.depth, output.camera, k.camera_half);
  cv::Mat confidence = resampleToCamera(output.confidence, output.camera, k.camera_half);
  depth.convertTo(k.depth_half, CV_16FC1);
  confidence.convertTo(k.confidence_half, CV_16FC1);
  bytes_ += bytesOf(k);
  keyframes_.push_back(std::move(k));
  while (keyframes_.size() > config_.max_keyframes) {
    bytes_ -= bytesOf(keyframes_.front());
    keyframes_.pop_front();
  }
}

void KeyframeStore::clear() {
  keyframes_.clear();
  bytes_ = 0;
}

const StoredKeyframe* KeyframeStore::find(std::int64_t keyframe_id) const {
  auto it =
      std::lower_bound(keyframes_.begin(), keyframes_.end(), keyframe_id,
                       [](const StoredKeyframe& k, std::int64_t id) { return k.keyframe_id < id; });
  return it != keyframes_.end() && it->keyframe_id == keyframe_id ? &*it : nullptr;
}

Frame KeyframeStore::frame(const StoredKeyframe& keyframe) const {
  Frame f = keyframe.meta;
  cv::Mat bgr = cv::imdecode(keyframe.jpeg, cv::IMREAD_COLOR);
  if (bgr.empty())
    throw Error("KeyframeStore: keyframe " + std::to_string(keyframe.keyframe_id) +
                ": its stored JPEG does not decode");
  cv::cvtColor(bgr, f.rgb, cv::COLOR_BGR2RGB);
  if (!keyframe.gt_depth_mm.empty()) {
    cv::Mat m;
    keyframe.gt_depth_mm.convertTo(m, CV_32FC1, 1e-3);
    m.setTo(std::numeric_limits<float>::quiet_NaN(), keyframe.gt_depth_mm == 0);
    f.ground_truth.depth_m = m;
  }
  return f;
}

stream::AnchorFrame KeyframeStore::anchor(const StoredKeyframe& keyframe) {
  stream::AnchorFrame a;
  a.keyframe_id = keyframe.keyframe_id;
  a.T_W_C = keyframe.T_W_C;
  keyframe.depth_half.convertTo(a.depth, CV_32FC1);
  keyframe.confidence_half.convertTo(a.confidence, CV_32FC1);
  a.camera = keyframe.camera_half;
  return a;
}

std::vector<std::int64_t> KeyframeStore::idsBetween(std::int64_t first, std::int64_t last,
                                                    int segment) const {
  std::vector<std::int64_t> ids;
  for (const StoredKeyframe& k : keyframes_) {
    if (k.keyframe_id >= first && k.keyframe_id <= last && k.segment == segment)
      ids.push_back(k.keyframe_id);
  }
  return ids;
}

std::size_t KeyframeStore::bytesOf(const StoredKeyframe& k) {
  return sizeof(StoredKeyframe) + k.jpeg.size() + k.gt_depth_mm.total() * k.gt_depth_mm.elemSize() +
         k.depth_half.total() * k.depth_half.elemSize() +
         k.confidence_half.total() * k.confidence_half.elemSize();
}

}  // namespace carve::loop
