#pragma once

#include <cstdint>
#include <string>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::sim {

// The camera paths through the built-in room.
enum class PathKind {
  kOrbit,       // an ellipse around the room centre, looking in across the room
  kLemniscate,  // a figure eight through the room centre, looking along the motion
};

// "orbit" / "lemniscate"; parsePathKind throws carve::Error listing the valid names.
const char* pathKindName(PathKind kind);
PathKind parsePathKind(const std::string& name);

// Everything the built-in scene dataset is made from. The option string names the fields:
// "frames=60,width=640,height=480,fov_deg=60,fx=0,fps=30,speed=0.5,path=orbit,seed=0,
// supersample=1,threads=0".
struct SimOptions {
  int frames = 60;
  int width = 640;
  int height = 480;
  double fov_deg = 60.0;  // horizontal field of view; used when fx is 0
  double fx = 0.0;        // focal length in pixels (fy = fx); 0 = from fov_deg
  double fps = 30.0;      // frame stamps are index / fps
  double speed = 0.5;     // m/s along the path (horizontal)
  PathKind path = PathKind::kOrbit;
  std::uint32_t seed = 0;  // varies the textures
  int supersample = 1;     // n x n rays per pixel for rgb; depth always from the centre ray
  int threads = 0;         // render threads; 0 = one per hardware thread

  std::string validate() const;  // empty = ok, else names the offending key

  // Centred principal point: cx = (width - 1) / 2, pixel centres at integer coordinates.
  geometry::PinholeCamera camera() const;

  // The canonical option string (every key, in the order above); parse(toString()) == *this.
  std::string toString() const;

  static const char* validKeys();  // "frames, width, ..." for error messages
};

// Parses "key=value,key=value" (empty = defaults). Throws carve::Error naming an unknown key
// (and listing the valid ones), a repeated key, or a key whose value is malformed or out of range.
SimOptions parseSimOptions(const std::string& text);

}  // namespace carve::sim
