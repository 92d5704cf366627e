cmake_minimum_required(VERSION 3.16)
project(carve_ros CXX)

# Two layers (DESIGN.md §1): a ROS-free core (src/core, include/carve_ros/core) and thin
# nodelets (src/ros). The core and its tools also build with plain CMake against any LibTorch:
#   cmake -S . -B build/core -DCARVE_WITH_ROS=OFF -DCMAKE_PREFIX_PATH=<libtorch>
option(CARVE_WITH_ROS "Build the ROS layer (needs catkin)" ON)
option(CARVE_SANITIZE "Build with AddressSanitizer + UBSan (tests)" OFF)
option(CARVE_SANITIZE_THREAD "Build with ThreadSanitizer (the threaded core: scripts/tsan)" OFF)
option(CARVE_BUILD_TESTS "Build the gtest suites" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra)
if(CARVE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(CARVE_SANITIZE_THREAD)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

# The real path of the checkout: the catkin workspace reaches it through links (scripts/setup),
# and tests look for ../shared beside the checkout, not beside the workspace.
get_filename_component(_carve_cmakelists "${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt" REALPATH)
get_filename_component(CARVE_SOURCE_DIR "${_carve_cmakelists}" DIRECTORY)

if(CARVE_WITH_ROS)
  find_package(catkin QUIET COMPONENTS
    roscpp nodelet pluginlib image_transport cv_bridge tf2 tf2_ros tf2_eigen tf2_geometry_msgs
    message_filters diagnostic_updater pcl_conversions sensor_msgs geometry_msgs nav_msgs
    visualization_msgs std_msgs std_srvs tf2_msgs rosbag message_generation)
  if(NOT catkin_FOUND)
    message(WARNING "catkin not found: building the ROS-free core only")
    set(CARVE_WITH_ROS OFF)
  endif()
endif()

if(CARVE_WITH_ROS)
  include(cmake/ros_layer.cmake)
else()
  set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

enable_testing()
include(cmake/core.cmake)
