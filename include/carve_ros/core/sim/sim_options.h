#pragma once

#include <cstdint>
#include <string>

#include "carve_ros/core/geometry/lens_distortion.h"
#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::sim {

// The camera paths through the built-in room.
enum class PathKind {
  kOrbit,       // an ellipse around the room centre, looking in across the room
  kLemniscate,  // a figure eight through the room centre, looking along the motion
  kLine,        // straight across the room (2 x radius_x), looking along the motion; it stops
                // at the far end (a place never revisited: loop closure's precision test)
};

// "orbit" / "lemniscate" / "line"; parsePathKind throws carve::Error listing the valid names.
const char* pathKindName(PathKind kind);
PathKind parsePathKind(const std::string& name);

// Everything the built-in scene dataset is made from. The option string names the fields:
// "frames=60,width=640,height=480,fov_deg=60,fx=0,fps=30,speed=0.5,path=orbit,seed=0,
// supersample=1,threads=0,distortion=none,tilt_deg=0,roll_deg=0".
//
// Lens distortion: distortion=plumb_bob takes k1,k2,p1,p2,k3 and distortion=equidistant takes
// k1,k2,k3,k4 (CameraInfo D order, OpenCV conventions: geometry::LensDistortion). A coefficient
// left out takes the model's default when the string is parsed: plumb_bob k1=-0.25, k2=0.08,
// p1=p2=k3=0 (a typical webcam's barrel, 11 % at the corners of a 60 degree image);
// equidistant k1..k4 = 0 (the ideal f * theta fisheye lens). Each pixel is rendered along the
// ray of its undistorted normalised coordinate, so the image looks like that lens's; camera()
// stays the pinhole K (CameraInfo K = P with this D).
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
  geometry::LensDistortion::Model distortion = geometry::LensDistortion::Model::kNone;
  double k1 = 0.0, k2 = 0.0, p1 = 0.0, p2 = 0.0, k3 = 0.0, k4 = 0.0;  // only the model's own
  double tilt_deg = 0.0;  // extra pitch down about the camera's x axis (on top of the path's)
  double roll_deg = 0.0;  // extra roll about the optical axis (right-handed about z forward)

  std::string validate() const;  // empty = ok, else names the offending key

  // Centred principal point: cx = (width - 1) / 2, pixel centres at integer coordinates.
  geometry::PinholeCamera camera() const;

  // The lens of the rendered images (model none = an ideal pinhole).
  geometry::LensDistortion lensDistortion() const;

  // The canonical option string (every key in the order above, of k1..k4 / p1, p2 only the
  // model's own); parse(toString()) == *this.
  std::string toString() const;

  static const char* validKeys();  // "frames, width, ..." for error messages

 private:
  std::string validateDistortion() const;  // validate()'s lens part
};

// Parses "key=value,key=value" (empty = defaults). Throws carve::Error naming an unknown key
// (and listing the valid ones), a repeated key, or a key whose value is malformed or out of range.
SimOptions parseSimOptions(const std::string& text);

}  // namespace carve::sim
