#pragma once

#include <memory>
#include <string>

#include <octomap/AbstractOccupancyOcTree.h>

namespace carve::mapping {

// The payload of an octomap_msgs/Octomap message, ROS-free: `data` goes into the message's
// int8[] data, `id` into id ("OcTree" / "ColorOcTree"), `binary` and `resolution` as named.
struct OctomapMessageData {
  std::string id;
  double resolution_m = 0.0;
  bool binary = true;
  std::string data;
};

// Binary (max-likelihood, 2 bits per node: writeBinaryData) or full (probabilities and colours:
// writeData) serialisation, as octomap_msgs' binaryMapToMsg / fullMapToMsg produce.
OctomapMessageData serializeBinary(const octomap::AbstractOccupancyOcTree& tree);
OctomapMessageData serializeFull(const octomap::AbstractOccupancyOcTree& tree);

// Rebuilds a tree from a message payload (what octomap_msgs' msgToMap does); throws carve::Error
// on an unknown id or corrupt data.
std::unique_ptr<octomap::AbstractOccupancyOcTree> deserialize(const OctomapMessageData& message);

// Writes `path`: ".bt" → binary file (writeBinaryConst, the tree is not modified), ".ot" → full
// file (write). Throws carve::Error on another extension or a failed write.
void saveMap(const octomap::AbstractOccupancyOcTree& tree, const std::string& path);

// Reads a .bt or .ot file back (throws carve::Error when it cannot).
std::unique_ptr<octomap::AbstractOccupancyOcTree> loadMap(const std::string& path);

}  // namespace carve::mapping
