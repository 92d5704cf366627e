#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace carve::eval {

// How predicted depth is scaled before scoring (DESIGN.md §5): one scale for the whole
// sequence (video depth), one per frame (monocular depth), or none (metric prediction). The
// scale is the median ratio gt/pred over the valid pixels it covers.
enum class DepthAlignment { kSequence, kFrame, kNone };
DepthAlignment parseDepthAlignment(const std::string& name);  // "sequence|frame|none"
std::string toString(DepthAlignment alignment);

struct DepthResult {
  double abs_rel = 0.0;  // mean |s d_pred - d| / d
  double delta1 = 0.0;   // fraction with max(s d_pred / d, d / (s d_pred)) < 1.25
  std::size_t frames = 0;
  std::size_t pixels = 0;  // valid in both
  double scale = 1.0;      // the sequence scale (kSequence), else 1 or the mean per-frame scale
};

// Scores depth maps (CV_32FC1 metres; 0, negative or NaN invalid). A prediction of another
// size is resized to its ground truth (nearest, so holes stay holes). Throws carve::Error on
// mismatched counts or when no pixel is valid.
DepthResult evaluateDepth(const std::vector<cv::Mat>& gt, const std::vector<cv::Mat>& pred,
                          DepthAlignment alignment = DepthAlignment::kSequence);

// A depth file as CV_32FC1 metres: 16-bit PNG in millimetres (0 invalid) or 32-bit float
// TIFF/EXR in metres (NaN/0 invalid); 65535 in a PNG is invalid too. Throws carve::Error
// naming the file.
cv::Mat readDepthFile(const std::filesystem::path& file);

struct DepthFolderResult {
  DepthResult metrics;
  std::size_t unmatched_gt = 0;  // ground-truth files without a prediction of the same stem
};

// Pairs the files of two folders by file name stem (000012.png <-> 000012.tiff), in name
// order. Throws carve::Error when a folder is missing or nothing matches.
DepthFolderResult evaluateDepthFolders(const std::filesystem::path& gt_dir,
                                       const std::filesystem::path& pred_dir,
                                       DepthAlignment alignment = DepthAlignment::kSequence);

// Every stride-th pixel of a CV_32FC1 depth map (nearest, starting at (0, 0)): what the metrics
// need at a fraction of the cost. Its camera: camera.scaled(1 / stride, 1 / stride, cols, rows).
cv::Mat subsampleDepth(const cv::Mat& depth, int stride);

}  // namespace carve::eval
