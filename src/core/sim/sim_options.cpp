#include "carve_ros/core/sim/sim_options.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>
#include <sstream>

#include "carve_ros/core/common/error.h"

namespace carve::sim {
namespace {

std::string trim(const std::string& s) {
  const auto begin = s.find_first_not_of(" \t");
  if (begin == std::string::npos) return "";
  const auto end = s.find_last_not_of(" \t");
  return s.substr(begin, end - begin + 1);
}

[[noreturn]] void badValue(const std::string& key, const std::string& expected,
                           const std::string& got) {
  throw Error("sim option '" + key + "': expected " + expected + ", got '" + got + "'");
}

long long parseInteger(const std::string& key, const std::string& value, long long lo,
                       long long hi) {
  const std::string expected =
      "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (value.empty()) badValue(key, expected, value);
  errno = 0;
  char* end = nullptr;
  const long long parsed = std::strtoll(value.c_str(), &end, 10);
  if (errno != 0 || *end != '\0' || parsed < lo || parsed > hi) badValue(key, expected, value);
  return parsed;
}

double parseReal(const std::string& key, const std::string& value) {
  if (value.empty()) badValue(key, "a number", value);
  errno = 0;
  char* end = nullptr;
  const double parsed = std::strtod(value.c_str(), &end);
  if (errno != 0 || *end != '\0' || !std::isfinite(parsed)) badValue(key, "a number", value);
  return parsed;
}

// The sim's own subset of the CameraInfo models.
geometry::LensDistortion::Model parseDistortionModel(const std::string& name) {
  using Model = geometry::LensDistortion::Model;
  if (name == "none") return Model::kNone;
  if (name == "plumb_bob") return Model::kPlumbBob;
  if (name == "equidistant") return Model::kEquidistant;
  throw Error("sim option 'distortion': expected one of none, plumb_bob, equidistant, got '" +
              name + "'");
}

}  // namespace

const char* pathKindName(PathKind kind) {
  switch (kind) {
    case PathKind::kOrbit:
      return "orbit";
    case PathKind::kLemniscate:
      return "lemniscate";
    case PathKind::kLine:
      return "line";
  }
  return "?";
}

PathKind parsePathKind(const std::string& name) {
  if (name == "orbit") return PathKind::kOrbit;
  if (name == "lemniscate") return PathKind::kLemniscate;
  if (name == "line") return PathKind::kLine;
  throw Error("sim option 'path': expected one of orbit, lemniscate, line, got '" + name + "'");
}

using Model = geometry::LensDistortion::Model;

const char* SimOptions::validKeys() {
  return "frames, width, height, fov_deg, fx, fps, speed, path, seed, supersample, threads, "
         "distortion (none, plumb_bob, equidistant), k1, k2, p1, p2, k3, k4, tilt_deg, roll_deg";
}

geometry::LensDistortion SimOptions::lensDistortion() const {
  switch (distortion) {
    case Model::kPlumbBob:
      return {Model::kPlumbBob, {k1, k2, p1, p2, k3}};
    case Model::kEquidistant:
      return {Model::kEquidistant, {k1, k2, k3, k4}};
    default:
      return {};
  }
}

std::string SimOptions::validate() const {
  std::ostringstream error;
  if (frames < 1 || frames > 1000000) {
    error << "sim option 'frames': expected 1..1000000, got " << frames;
  } else if (width < 4 || width > 8192) {
    error << "sim option 'width': expected 4..8192 pixels, got " << width;
  } else if (height < 4 || height > 8192) {
    error << "sim option 'height': expected 4..8192 pixels, got " << height;
  } else if (!(fov_deg > 1.0 && fov_deg < 170.0)) {
    error << "sim option 'fov_deg': expected a horizontal field of view in (1, 170) degrees, got "
          << fov_deg;
  } else if (!(fx >= 0.0) || !std::isfinite(fx)) {
    error << "sim option 'fx': expected a focal length > 0 pixels (or 0 = from fov_deg), got "
          << fx;
  } else if (!(fps > 0.0 && fps <= 10000.0)) {
    error << "sim option 'fps': expected (0, 10000] frames per second, got " << fps;
  } else if (!(speed >= 0.0 && speed <= 20.0)) {
    error << "sim option 'speed': expected [0, 20] m/s, got " << speed;
  } else if (supersample < 1 || supersample > 4) {
    error << "sim option 'supersample': expected 1..4 rays per pixel side, got " << supersample;
  } else if (threads < 0 || threads > 256) {
    error << "sim option 'threads': expected 0..256 (0 = all hardware threads), got " << threads;
  } else if (!(std::abs(tilt_deg) <= 60.0)) {
    error << "sim option 'tilt_deg': expected [-60, 60] degrees (the room stays in view), got "
          << tilt_deg;
  } else if (!(std::abs(roll_deg) <= 180.0)) {
    error << "sim option 'roll_deg': expected [-180, 180] degrees, got " << roll_deg;
  }
  if (!error.str().empty()) return error.str();
  return validateDistortion();
}

std::string SimOptions::validateDistortion() const {
  const struct {
    const char* key;
    double value;
    bool plumb_bob, equidistant;  // which models take it
  } coefficients[] = {{"k1", k1, true, true},  {"k2", k2, true, true}, {"p1", p1, true, false},
                      {"p2", p2, true, false}, {"k3", k3, true, true}, {"k4", k4, false, true}};
  const char* model = geometry::LensDistortion::modelName(distortion);
  for (const auto& c : coefficients) {
    if (!std::isfinite(c.value)) {
      return std::string("sim option '") + c.key + "': expected a finite coefficient";
    }
    const bool taken = (distortion == Model::kPlumbBob && c.plumb_bob) ||
                       (distortion == Model::kEquidistant && c.equidistant);
    if (!taken && c.value != 0.0) {
      return std::string("sim option '") + c.key + "': not a coefficient of distortion=" + model +
             " (plumb_bob takes k1, k2, p1, p2, k3; equidistant k1, k2, k3, k4)";
    }
  }
  if (distortion != Model::kNone && distortion != Model::kPlumbBob &&
      distortion != Model::kEquidistant) {
    return std::string("sim option 'distortion': expected none, plumb_bob or equidistant, got ") +
           model;
  }
  // Every pixel must have a ray: the model must be invertible out to the image corners.
  const geometry::LensDistortion lens = lensDistortion();
  const geometry::PinholeCamera pinhole = camera();
  for (const double u : {0.0, 0.5 * (width - 1), width - 1.0}) {
    for (const double v : {0.0, 0.5 * (height - 1), height - 1.0}) {
      const Eigen::Vector2d distorted((u - pinhole.cx) / pinhole.fx, (v - pinhole.cy) / pinhole.fy);
      double residual = 0.0;
      const Eigen::Vector2d xy = lens.undistortNormalised(distorted, &residual);
      if (!(residual < geometry::LensDistortion::kInverseTolerance) || !xy.allFinite()) {
        std::ostringstream error;
        error << "sim option 'distortion': " << model << " with these coefficients folds over "
              << "inside the image (pixel " << u << "," << v << " has no undistorted ray); "
              << "expected a lens invertible out to the corners";
        return error.str();
      }
    }
  }
  return "";
}

geometry::PinholeCamera SimOptions::camera() const {
  const double pi = 3.14159265358979323846;
  const double f = fx > 0.0 ? fx : 0.5 * width / std::tan(0.5 * fov_deg * pi / 180.0);
  return geometry::PinholeCamera{f, f, 0.5 * (width - 1), 0.5 * (height - 1), width, height};
}

std::string SimOptions::toString() const {
  std::ostringstream s;
  s.precision(std::numeric_limits<double>::max_digits10);
  s << "frames=" << frames << ",width=" << width << ",height=" << height << ",fov_deg=" << fov_deg
    << ",fx=" << fx << ",fps=" << fps << ",speed=" << speed << ",path=" << pathKindName(path)
    << ",seed=" << seed << ",supersample=" << supersample << ",threads=" << threads
    << ",distortion=" << geometry::LensDistortion::modelName(distortion);
  if (distortion == Model::kPlumbBob) {
    s << ",k1=" << k1 << ",k2=" << k2 << ",p1=" << p1 << ",p2=" << p2 << ",k3=" << k3;
  } else if (distortion == Model::kEquidistant) {
    s << ",k1=" << k1 << ",k2=" << k2 << ",k3=" << k3 << ",k4=" << k4;
  }
  s << ",tilt_deg=" << tilt_deg << ",roll_deg=" << roll_deg;
  return s.str();
}

SimOptions parseSimOptions(const std::string& text) {
  SimOptions options;
  std::set<std::string> seen;
  std::istringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    item = trim(item);
    if (item.empty()) continue;
    const auto eq = item.find('=');
    if (eq == std::string::npos) {
      throw Error("sim option '" + item +
                  "': expected key=value (valid keys: " + SimOptions::validKeys() + ")");
    }
    const std::string key = trim(item.substr(0, eq));
    const std::string value = trim(item.substr(eq + 1));
    if (!seen.insert(key).second) throw Error("sim option '" + key + "' is given twice");
    if (key == "frames") {
      options.frames = static_cast<int>(parseInteger(key, value, 1, 1000000));
    } else if (key == "width") {
      options.width = static_cast<int>(parseInteger(key, value, 4, 8192));
    } else if (key == "height") {
      options.height = static_cast<int>(parseInteger(key, value, 4, 8192));
    } else if (key == "fov_deg") {
      options.fov_deg = parseReal(key, value);
    } else if (key == "fx") {
      options.fx = parseReal(key, value);
    } else if (key == "fps") {
      options.fps = parseReal(key, value);
    } else if (key == "speed") {
      options.speed = parseReal(key, value);
    } else if (key == "path") {
      options.path = parsePathKind(value);
    } else if (key == "seed") {
      options.seed = static_cast<std::uint32_t>(parseInteger(key, value, 0, 4294967295LL));
    } else if (key == "supersample") {
      options.supersample = static_cast<int>(parseInteger(key, value, 1, 4));
    } else if (key == "threads") {
      options.threads = static_cast<int>(parseInteger(key, value, 0, 256));
    } else if (key == "distortion") {
      options.distortion = parseDistortionModel(value);
    } else if (key == "k1") {
      options.k1 = parseReal(key, value);
    } else if (key == "k2") {
      options.k2 = parseReal(key, value);
    } else if (key == "p1") {
      options.p1 = parseReal(key, value);
    } else if (key == "p2") {
      options.p2 = parseReal(key, value);
    } else if (key == "k3") {
      options.k3 = parseReal(key, value);
    } else if (key == "k4") {
      options.k4 = parseReal(key, value);
    } else if (key == "tilt_deg") {
      options.tilt_deg = parseReal(key, value);
    } else if (key == "roll_deg") {
      options.roll_deg = parseReal(key, value);
    } else {
      throw Error("unknown sim option '" + key + "' (valid keys: " + SimOptions::validKeys() + ")");
    }
  }
  // A named model's coefficients that were not given take its defaults (see the header).
  if (options.distortion == Model::kPlumbBob) {
    if (!seen.count("k1")) options.k1 = -0.25;
    if (!seen.count("k2")) options.k2 = 0.08;
  }
  const std::string error = options.validate();
  if (!error.empty()) throw Error(error);
  return options;
}

}  // namespace carve::sim
