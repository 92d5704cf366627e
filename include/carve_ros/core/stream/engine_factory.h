#pragma once

#include <memory>
#include <string>

#include "carve_ros/core/stream/window_engine.h"

namespace carve::stream {

// What the nodelet and the offline tool need to build an engine; one place decides which
// implementation a name means.
struct EngineSpec {
  std::string kind = "network";  // network | groundtruth
  // network
  std::string weights;      // model.safetensors
  std::string config;       // config.json ("" = VGGT-1B)
  std::string key_mapping;  // optional JSON key mapping
  std::string device = "cpu";
  std::string dtype = "fp32";
  std::string mode = "crop";  // preprocessing: crop | pad
  int threads = 0;
  // groundtruth
  std::string corrupt;  // "depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=N" ("" = exact)

  std::string validate() const;
};

// Throws carve::Error naming the problem (unknown kind, missing weights file, bad config).
std::unique_ptr<WindowEngine> makeWindowEngine(const EngineSpec& spec);

}  // namespace carve::stream
