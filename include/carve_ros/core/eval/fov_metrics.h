#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace carve::eval {

// Per-frame field of view (radians); a missing axis is NaN.
struct FrameFov {
  std::string name;  // matching key when every entry has one
  long index = -1;   // matching key when every entry has one (and names are absent)
  double fov_x_rad = 0.0;
  double fov_y_rad = 0.0;
};

// Reads a JSON list of frames: a top-level array, {"frames": [...]}, or {"name": {...}}. Each
// entry gives its FoV as fov_x_rad/fov_y_rad, fov_x_deg/fov_y_deg, fov_x/fov_y (radians),
// fx/fy with width/height, or K (3x3 or 9 numbers) with width/height; optionally "name" and
// "index" (or "frame"). Throws carve::Error naming the file and the entry.
std::vector<FrameFov> readFovJson(const std::filesystem::path& file);

struct FovResult {
  double fov_rel = 0.0;    // mean over frames and available axes of |fov_pred - fov_gt| / fov_gt
  double fov_rel_x = 0.0;  // horizontal only (NaN when no frame has it)
  double fov_rel_y = 0.0;
  std::size_t frames = 0;
};

// Matches by name, else by index, else by position; a single ground-truth entry applies to
// every prediction (one camera). Throws carve::Error when nothing matches.
FovResult evaluateFov(const std::vector<FrameFov>& gt, const std::vector<FrameFov>& pred);

}  // namespace carve::eval
