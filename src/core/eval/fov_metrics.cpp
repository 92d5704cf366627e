#include "carve_ros/core/eval/fov_metrics.h"

#include <cmath>
#include <fstream>
#include <limits>
#include <map>

#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::eval {
namespace {

using nlohmann::json;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double number(const json& entry, const char* key, const std::string& where) {
  const auto& v = entry.at(key);
  if (!v.is_number()) throw Error(where + ": '" + key + "' must be a number");
  return v.get<double>();
}

FrameFov parseEntry(const json& entry, const std::string& where) {
  if (!entry.is_object()) throw Error(where + ": expected an object");
  FrameFov fov;
  fov.fov_x_rad = fov.fov_y_rad = kNaN;
  if (entry.contains("name") && entry["name"].is_string()) fov.name = entry["name"];
  for (const char* key : {"index", "frame"}) {
    if (entry.contains(key) && entry[key].is_number_integer()) fov.index = entry[key];
  }
  auto has = [&](const char* key) { return entry.contains(key); };
  if (has("fov_x_rad") || has("fov_y_rad")) {
    if (has("fov_x_rad")) fov.fov_x_rad = number(entry, "fov_x_rad", where);
    if (has("fov_y_rad")) fov.fov_y_rad = number(entry, "fov_y_rad", where);
  } else if (has("fov_x_deg") || has("fov_y_deg")) {
    if (has("fov_x_deg")) fov.fov_x_rad = number(entry, "fov_x_deg", where) * M_PI / 180.0;
    if (has("fov_y_deg")) fov.fov_y_rad = number(entry, "fov_y_deg", where) * M_PI / 180.0;
  } else if (has("fov_x") || has("fov_y")) {
    if (has("fov_x")) fov.fov_x_rad = number(entry, "fov_x", where);
    if (has("fov_y")) fov.fov_y_rad = number(entry, "fov_y", where);
  } else if ((has("fx") || has("K")) && has("width") && has("height")) {
    double fx = 0.0, fy = 0.0;
    if (has("fx")) {
      fx = number(entry, "fx", where);
      fy = has("fy") ? number(entry, "fy", where) : fx;
    } else {
      std::vector<double> k;
      for (const auto& row : entry["K"]) {
        if (row.is_array()) {
          for (const auto& v : row) k.push_back(v.get<double>());
        } else {
          k.push_back(row.get<double>());
        }
      }
      if (k.size() != 9) throw Error(where + ": K must hold 9 numbers");
      fx = k[0];
      fy = k[4];
    }
    if (!(fx > 0.0) || !(fy > 0.0)) throw Error(where + ": focal lengths must be > 0");
    fov.fov_x_rad = 2.0 * std::atan(0.5 * number(entry, "width", where) / fx);
    fov.fov_y_rad = 2.0 * std::atan(0.5 * number(entry, "height", where) / fy);
  } else {
    throw Error(where +
                ": no field of view (expected fov_x_rad/fov_y_rad, fov_x_deg/fov_y_deg, "
                "fov_x/fov_y, or fx/fy or K with width/height)");
  }
  return fov;
}

}  // namespace

std::vector<FrameFov> readFovJson(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw Error("cannot open FoV file " + file.string());
  json root;
  try {
    root = json::parse(in);
  } catch (const json::exception& e) {
    throw Error("FoV file " + file.string() + ": invalid JSON (" + e.what() + ")");
  }
  std::vector<FrameFov> frames;
  try {
    if (root.is_object() && root.contains("frames")) root = root["frames"];
    if (root.is_array()) {
      for (std::size_t i = 0; i < root.size(); ++i) {
        frames.push_back(parseEntry(root[i], file.string() + " entry " + std::to_string(i)));
      }
    } else if (root.is_object()) {
      if (root.contains("fx") || root.contains("K") || root.contains("fov_x") ||
          root.contains("fov_x_rad") || root.contains("fov_x_deg")) {
        frames.push_back(parseEntry(root, file.string()));  // one camera for all frames
      } else {
        for (const auto& [name, entry] : root.items()) {
          FrameFov fov = parseEntry(entry, file.string() + " entry '" + name + "'");
          fov.name = name;
          frames.push_back(fov);
        }
      }
    } else {
      throw Error("FoV file " + file.string() + ": expected an array or an object");
    }
  } catch (const json::exception& e) {
    throw Error("FoV file " + file.string() + ": " + e.what());
  }
  if (frames.empty()) throw Error("FoV file " + file.string() + " lists no frames");
  return frames;
}

FovResult evaluateFov(const std::vector<FrameFov>& gt, const std::vector<FrameFov>& pred) {
  auto allNamed = [](const std::vector<FrameFov>& v) {
    for (const auto& f : v) {
      if (f.name.empty()) return false;
    }
    return true;
  };
  auto allIndexed = [](const std::vector<FrameFov>& v) {
    for (const auto& f : v) {
      if (f.index < 0) return false;
    }
    return true;
  };
  std::vector<std::pair<const FrameFov*, const FrameFov*>> matched;
  if (gt.size() == 1) {
    for (const auto& p : pred) matched.emplace_back(&gt[0], &p);
  } else if (allNamed(gt) && allNamed(pred)) {
    std::map<std::string, const FrameFov*> by_name;
    for (const auto& g : gt) by_name[g.name] = &g;
    for (const auto& p : pred) {
      if (by_name.count(p.name)) matched.emplace_back(by_name[p.name], &p);
    }
  } else if (allIndexed(gt) && allIndexed(pred)) {
    std::map<long, const FrameFov*> by_index;
    for (const auto& g : gt) by_index[g.index] = &g;
    for (const auto& p : pred) {
      if (by_index.count(p.index)) matched.emplace_back(by_index[p.index], &p);
    }
  } else {
    if (gt.size() != pred.size()) {
      throw Error("FoV evaluation: entries have neither names nor indices and the counts differ (" +
                  std::to_string(gt.size()) + " vs " + std::to_string(pred.size()) + ")");
    }
    for (std::size_t i = 0; i < gt.size(); ++i) matched.emplace_back(&gt[i], &pred[i]);
  }
  double sum = 0.0, sum_x = 0.0, sum_y = 0.0;
  int n_x = 0, n_y = 0;
  FovResult result;
  for (const auto& [g, p] : matched) {
    double frame_sum = 0.0;
    int frame_n = 0;
    if (std::isfinite(g->fov_x_rad) && std::isfinite(p->fov_x_rad) && g->fov_x_rad > 0.0) {
      const double e = std::abs(p->fov_x_rad - g->fov_x_rad) / g->fov_x_rad;
      sum_x += e;
      frame_sum += e;
      ++n_x;
      ++frame_n;
    }
    if (std::isfinite(g->fov_y_rad) && std::isfinite(p->fov_y_rad) && g->fov_y_rad > 0.0) {
      const double e = std::abs(p->fov_y_rad - g->fov_y_rad) / g->fov_y_rad;
      sum_y += e;
      frame_sum += e;
      ++n_y;
      ++frame_n;
    }
    if (frame_n == 0) continue;
    sum += frame_sum / frame_n;
    ++result.frames;
  }
  if (result.frames == 0) throw Error("FoV evaluation: no frame matches with a comparable FoV");
  result.fov_rel = sum / result.frames;
  result.fov_rel_x = n_x ? sum_x / n_x : kNaN;
  result.fov_rel_y = n_y ? sum_y / n_y : kNaN;
  return result;
}

}  // namespace carve::eval
