// carve_params_doc: prints the nodelets' parameter tables as Markdown (pasted into README.md;
// test/ros/carve_params_test.cpp checks that the README lists every parameter).
#include <iostream>

#include "carve_ros/ros/carve_params.h"
#include "carve_ros/ros/octomap_params.h"

int main() {
  std::cout << "### CarveNodelet parameters\n\n"
            << carve_ros::markdownTable(carve_ros::carveNodeletParams()) << "\n"
            << "### OctomapNodelet parameters\n\n"
            << carve_ros::markdownTable(carve_ros::octomapNodeletParams());
  return 0;
}
