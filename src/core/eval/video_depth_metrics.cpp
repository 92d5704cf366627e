#include "carve_ros/core/eval/video_depth_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::eval {
namespace {

bool valid(float d) { return std::isfinite(d) && d > 0.0f; }

double median(std::vector<float>& values) {
  const std::size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  const double upper = values[mid];
  if (values.size() % 2) return upper;
  return 0.5 * (upper + *std::max_element(values.begin(), values.begin() + mid));
}

// The prediction at the ground truth's size (nearest, so holes stay holes).
cv::Mat atSizeOf(const cv::Mat& gt, const cv::Mat& pred, std::size_t frame) {
  if (gt.type() != CV_32FC1 || pred.type() != CV_32FC1) {
    throw Error("depth evaluation: frame " + std::to_string(frame) + " is not CV_32FC1");
  }
  if (pred.size() == gt.size()) return pred;
  cv::Mat resized;
  cv::resize(pred, resized, gt.size(), 0, 0, cv::INTER_NEAREST);
  return resized;
}

// Ratios gt/pred over the pixels valid in both; pred is already at gt's size.
void collectRatios(const cv::Mat& gt, const cv::Mat& pred, std::vector<float>& ratios) {
  for (int y = 0; y < gt.rows; ++y) {
    const float* g = gt.ptr<float>(y);
    const float* p = pred.ptr<float>(y);
    for (int x = 0; x < gt.cols; ++x) {
      if (valid(g[x]) && valid(p[x])) ratios.push_back(g[x] / p[x]);
    }
  }
}

// Running AbsRel / delta1 sums.
struct DepthSums {
  double sum_rel = 0.0;
  std::size_t inliers = 0;
  std::size_t pixels = 0;
  std::size_t frames = 0;

  void add(const cv::Mat& gt, const cv::Mat& pred, double scale) {
    ++frames;
    for (int y = 0; y < gt.rows; ++y) {
      const float* g = gt.ptr<float>(y);
      const float* p = pred.ptr<float>(y);
      for (int x = 0; x < gt.cols; ++x) {
        if (!valid(g[x]) || !valid(p[x])) continue;
        const double d = g[x];
        const double e = scale * p[x];
        sum_rel += std::abs(e - d) / d;
        inliers += std::max(e / d, d / e) < 1.25;
        ++pixels;
      }
    }
  }
  DepthResult result(double scale) const {
    if (pixels == 0) throw Error("depth evaluation: no pixel is valid in both");
    DepthResult r;
    r.abs_rel = sum_rel / pixels;
    r.delta1 = static_cast<double>(inliers) / pixels;
    r.frames = frames;
    r.pixels = pixels;
    r.scale = scale;
    return r;
  }
};

// Scores frame pairs produced by `load(i, gt, pred)`; a sequence scale needs two passes, so
// frames are loaded twice rather than held (a 300-frame VGA sequence is ~0.7 GB of floats).
template <typename Load>
DepthResult evaluatePairs(std::size_t count, DepthAlignment alignment, Load&& load) {
  double scale = 1.0;
  cv::Mat gt, pred;
  if (alignment == DepthAlignment::kSequence) {
    std::vector<float> ratios;
    for (std::size_t i = 0; i < count; ++i) {
      load(i, gt, pred);
      collectRatios(gt, pred, ratios);
    }
    if (ratios.empty()) throw Error("depth evaluation: no pixel is valid in both");
    scale = median(ratios);
  }
  DepthSums sums;
  double scale_sum = 0.0;
  std::size_t scaled = 0;
  for (std::size_t i = 0; i < count; ++i) {
    load(i, gt, pred);
    double frame_scale = scale;
    if (alignment == DepthAlignment::kFrame) {
      std::vector<float> ratios;
      collectRatios(gt, pred, ratios);
      if (!ratios.empty()) {
        frame_scale = median(ratios);
        scale_sum += frame_scale;
        ++scaled;
      }
    }
    sums.add(gt, pred, frame_scale);
  }
  return sums.result(alignment == DepthAlignment::kFrame ? (scaled ? scale_sum / scaled : 1.0)
                                                         : scale);
}

bool isDepthFile(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".tif" || ext == ".tiff" || ext == ".exr";
}

}  // namespace

DepthAlignment parseDepthAlignment(const std::string& name) {
  if (name == "sequence") return DepthAlignment::kSequence;
  if (name == "frame") return DepthAlignment::kFrame;
  if (name == "none") return DepthAlignment::kNone;
  throw Error("unknown depth alignment '" + name + "' (valid: sequence, frame, none)");
}

std::string toString(DepthAlignment alignment) {
  switch (alignment) {
    case DepthAlignment::kSequence:
      return "sequence";
    case DepthAlignment::kFrame:
      return "frame";
    case DepthAlignment::kNone:
      return "none";
  }
  return "?";
}

DepthResult evaluateDepth(const std::vector<cv::Mat>& gt, const std::vector<cv::Mat>& pred,
                          DepthAlignment alignment) {
  if (gt.size() != pred.size()) {
    throw Error("depth evaluation: " + std::to_string(gt.size()) + " ground-truth maps but " +
                std::to_string(pred.size()) + " predictions");
  }
  return evaluatePairs(gt.size(), alignment, [&](std::size_t i, cv::Mat& g, cv::Mat& p) {
    g = gt[i];
    p = atSizeOf(gt[i], pred[i], i);
  });
}

cv::Mat readDepthFile(const std::filesystem::path& file) {
  // OpenCV reads EXR only when asked to (security default); we are asked to read one.
  setenv("OPENCV_IO_ENABLE_OPENEXR", "1", 0);
  const cv::Mat raw = cv::imread(file.string(), cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE);
  if (raw.empty()) throw Error("cannot read depth file " + file.string());
  cv::Mat depth;
  if (raw.type() == CV_16UC1) {
    raw.convertTo(depth, CV_32FC1, 1e-3);
    depth.setTo(0.0f, raw == 65535);  // saturated = invalid (7-Scenes, Kinect drivers)
  } else if (raw.type() == CV_32FC1) {
    depth = raw;
  } else {
    throw Error("depth file " + file.string() +
                ": expected 16-bit PNG (mm) or 32-bit float TIFF/EXR (m), got OpenCV type " +
                std::to_string(raw.type()));
  }
  return depth;
}

DepthFolderResult evaluateDepthFolders(const std::filesystem::path& gt_dir,
                                       const std::filesystem::path& pred_dir,
                                       DepthAlignment alignment) {
  auto list = [](const std::filesystem::path& dir) {
    if (!std::filesystem::is_directory(dir)) {
      throw Error("depth folder " + dir.string() + " does not exist");
    }
    std::map<std::string, std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      if (entry.is_regular_file() && isDepthFile(entry.path())) {
        files[entry.path().stem().string()] = entry.path();
      }
    }
    return files;
  };
  const auto gt_files = list(gt_dir);
  const auto pred_files = list(pred_dir);
  DepthFolderResult result;
  std::vector<std::pair<std::filesystem::path, std::filesystem::path>> pairs;
  for (const auto& [stem, file] : gt_files) {
    const auto it = pred_files.find(stem);
    if (it == pred_files.end()) {
      ++result.unmatched_gt;
    } else {
      pairs.emplace_back(file, it->second);
    }
  }
  if (pairs.empty()) {
    throw Error("no depth file of " + pred_dir.string() + " matches a file name in " +
                gt_dir.string());
  }
  result.metrics =
      evaluatePairs(pairs.size(), alignment, [&](std::size_t i, cv::Mat& g, cv::Mat& p) {
        g = readDepthFile(pairs[i].first);
        p = atSizeOf(g, readDepthFile(pairs[i].second), i);
      });
  return result;
}

cv::Mat subsampleDepth(const cv::Mat& depth, int stride) {
  if (depth.type() != CV_32FC1 || stride < 1) {
    throw Error("subsampleDepth: expected a CV_32FC1 depth map and a stride >= 1");
  }
  cv::Mat out((depth.rows + stride - 1) / stride, (depth.cols + stride - 1) / stride, CV_32FC1);
  for (int v = 0; v < out.rows; ++v) {
    const float* in = depth.ptr<float>(v * stride);
    float* o = out.ptr<float>(v);
    for (int u = 0; u < out.cols; ++u) o[u] = in[u * stride];
  }
  return out;
}

}  // namespace carve::eval
