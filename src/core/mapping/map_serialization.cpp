#include "carve_ros/core/mapping/map_serialization.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include "carve_ros/core/common/error.h"

namespace carve::mapping {

OctomapMessageData serializeBinary(const octomap::AbstractOccupancyOcTree& tree) {
  std::ostringstream stream(std::ios_base::out | std::ios_base::binary);
  tree.writeBinaryData(stream);
  if (!stream) throw Error("serializeBinary: writing the " + tree.getTreeType() + " failed");
  return OctomapMessageData{tree.getTreeType(), tree.getResolution(), true, stream.str()};
}

OctomapMessageData serializeFull(const octomap::AbstractOccupancyOcTree& tree) {
  std::ostringstream stream(std::ios_base::out | std::ios_base::binary);
  tree.writeData(stream);
  if (!stream) throw Error("serializeFull: writing the " + tree.getTreeType() + " failed");
  return OctomapMessageData{tree.getTreeType(), tree.getResolution(), false, stream.str()};
}

std::unique_ptr<octomap::AbstractOccupancyOcTree> deserialize(const OctomapMessageData& message) {
  if (!(message.resolution_m > 0.0)) {
    throw Error("deserialize: resolution " + std::to_string(message.resolution_m) +
                ", expected > 0");
  }
  std::unique_ptr<octomap::AbstractOccupancyOcTree> tree;
  if (message.id == "OcTree") {
    tree = std::make_unique<octomap::OcTree>(message.resolution_m);
  } else if (message.id == "ColorOcTree") {
    tree = std::make_unique<octomap::ColorOcTree>(message.resolution_m);
  } else {
    throw Error("deserialize: map id '" + message.id + "', expected OcTree or ColorOcTree");
  }
  std::istringstream stream(message.data, std::ios_base::in | std::ios_base::binary);
  if (message.binary) {
    tree->readBinaryData(stream);
  } else {
    tree->readData(stream);
  }
  if (!stream && !stream.eof()) throw Error("deserialize: corrupt " + message.id + " data");
  return tree;
}

void saveMap(const octomap::AbstractOccupancyOcTree& tree, const std::string& path) {
  const std::string extension = std::filesystem::path(path).extension().string();
  bool ok = false;
  if (extension == ".bt") {
    ok = tree.writeBinaryConst(path);
  } else if (extension == ".ot") {
    ok = tree.write(path);
  } else {
    throw Error("map file '" + path + "': extension '" + extension +
                "', expected .bt (binary) or .ot (full)");
  }
  if (!ok) throw Error("map file '" + path + "': writing failed");
}

std::unique_ptr<octomap::AbstractOccupancyOcTree> loadMap(const std::string& path) {
  const std::string extension = std::filesystem::path(path).extension().string();
  if (!std::filesystem::exists(path)) throw Error("map file '" + path + "' does not exist");
  if (extension == ".bt") {
    auto tree = std::make_unique<octomap::OcTree>(0.1);
    if (!tree->readBinary(path)) throw Error("map file '" + path + "': not a readable .bt file");
    return tree;
  }
  if (extension == ".ot") {
    std::unique_ptr<octomap::AbstractOcTree> tree(octomap::AbstractOcTree::read(path));
    auto* occupancy = dynamic_cast<octomap::AbstractOccupancyOcTree*>(tree.get());
    if (occupancy == nullptr) throw Error("map file '" + path + "': not a readable .ot file");
    tree.release();
    return std::unique_ptr<octomap::AbstractOccupancyOcTree>(occupancy);
  }
  throw Error("map file '" + path + "': extension '" + extension +
              "', expected .bt (binary) or .ot (full)");
}

}  // namespace carve::mapping
