# libFuzzer harnesses (issue 11), a CMake project of its own: clang-15, ASan + UBSan, and only
# the sources each harness needs, not the whole package. Built by scripts/fuzz into build/fuzz:
#   cmake -S test/fuzz -B build/fuzz -DCMAKE_CXX_COMPILER=clang++-15 && make -C build/fuzz
# Targets: carve_fuzz_<name> for safetensors, model_config, key_mapping, bag, ros_image,
# ros_cloud, ros_camera_info, compressed_image; carve_fuzz_make_seeds writes test/fuzz/corpus.
cmake_minimum_required(VERSION 3.16)
project(carve_fuzz CXX)

if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz harnesses need clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-15")
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O1 -g")

get_filename_component(CARVE_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../.." REALPATH)
set(SRC ${CARVE_ROOT}/src)

# Every translation unit is instrumented (coverage for libFuzzer, ASan, UBSan that aborts);
# _GLIBCXX_ASSERTIONS adds libstdc++'s bounds checks (vector::operator[] and friends).
set(CARVE_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
add_compile_options(${CARVE_SANITIZE} -fsanitize=fuzzer-no-link -D_GLIBCXX_ASSERTIONS
                    -Wall -Wextra -Wno-unused-parameter)
add_link_options(${CARVE_SANITIZE})

find_package(Eigen3 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(BZip2 REQUIRED)
find_path(LZ4_INCLUDE_DIR lz4frame.h REQUIRED)
find_library(LZ4_LIBRARY lz4 REQUIRED)

include_directories(${CARVE_ROOT}/include)

# Sources of the code under test, as static libraries so a harness pulls in only what it uses.
file(GLOB COMMON_SRCS CONFIGURE_DEPENDS ${SRC}/core/common/*.cpp)  # log + the message validators
add_library(fuzz_common STATIC ${COMMON_SRCS} ${SRC}/core/geometry/pinhole_camera.cpp)
target_link_libraries(fuzz_common PUBLIC Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs)

add_library(fuzz_json STATIC ${SRC}/core/engine/safetensors.cpp
                             ${SRC}/core/engine/model_config.cpp)
target_link_libraries(fuzz_json PUBLIC fuzz_common nlohmann_json::nlohmann_json)

add_library(fuzz_dataset STATIC ${SRC}/core/dataset/bag_dataset.cpp
                                ${SRC}/core/dataset/rosbag_reader.cpp
                                ${SRC}/core/dataset/ros_messages.cpp
                                ${SRC}/core/dataset/dataset_io.cpp)
target_include_directories(fuzz_dataset PRIVATE ${SRC}/core/dataset ${LZ4_INCLUDE_DIR})
target_compile_definitions(fuzz_dataset PRIVATE CARVE_HAVE_LZ4)
target_link_libraries(fuzz_dataset PUBLIC fuzz_common opencv_core opencv_imgproc opencv_imgcodecs
                      BZip2::BZip2 ${LZ4_LIBRARY})

# The ROS conversions: Debian's ROS headers in /usr/include; carve_ros/Octomap.h is generated
# here from msg/Octomap.msg (the catkin build generates it in its devel space).
set(GEN_DIR ${CMAKE_BINARY_DIR}/gen)
# Debian's interpreter: its genmsg module is not visible to a pyenv python3 first on PATH.
find_program(ROS_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
add_custom_command(
  OUTPUT ${GEN_DIR}/carve_ros/Octomap.h
  COMMAND ${ROS_PYTHON} /usr/lib/gencpp/gen_cpp.py ${CARVE_ROOT}/msg/Octomap.msg -p carve_ros
          -o ${GEN_DIR}/carve_ros -I carve_ros:${CARVE_ROOT}/msg -I std_msgs:/usr/share/std_msgs/msg
          -e /usr/share/gencpp
  DEPENDS ${CARVE_ROOT}/msg/Octomap.msg)
add_custom_target(fuzz_messages DEPENDS ${GEN_DIR}/carve_ros/Octomap.h)
find_library(ROSCPP_SERIALIZATION roscpp_serialization REQUIRED)
find_library(ROSTIME rostime REQUIRED)
find_library(CV_BRIDGE cv_bridge REQUIRED)
find_library(OCTOMAP octomap REQUIRED)
find_library(OCTOMATH octomath REQUIRED)
add_library(fuzz_ros STATIC ${SRC}/ros/conversions.cpp ${SRC}/ros/map_conversions.cpp
                            ${SRC}/core/mapping/occupied_voxels.cpp)  # map_conversions uses it
add_dependencies(fuzz_ros fuzz_messages)
target_include_directories(fuzz_ros PUBLIC ${GEN_DIR} PRIVATE ${SRC}/core/mapping)
target_link_libraries(fuzz_ros PUBLIC fuzz_common ${CV_BRIDGE} ${ROSCPP_SERIALIZATION} ${ROSTIME}
                      opencv_core opencv_imgproc ${OCTOMAP} ${OCTOMATH})

# carve_fuzz_<name> from <name>_fuzz.cpp.
function(carve_fuzz_target name)
  add_executable(carve_fuzz_${name} ${name}_fuzz.cpp)
  target_link_options(carve_fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(carve_fuzz_${name} PRIVATE ${ARGN})
endfunction()
carve_fuzz_target(safetensors fuzz_json)
carve_fuzz_target(model_config fuzz_json)
carve_fuzz_target(bag fuzz_dataset)
carve_fuzz_target(ros_image fuzz_ros)
carve_fuzz_target(ros_cloud fuzz_ros)
carve_fuzz_target(ros_camera_info fuzz_ros)
carve_fuzz_target(compressed_image fuzz_common)

# KeyMapping lives in weights.cpp beside the Torch loader: link LibTorch (the harness only runs
# the JSON reader; LibTorch itself is not instrumented).
find_package(Torch REQUIRED)
add_library(fuzz_weights STATIC ${SRC}/core/engine/weights.cpp)
target_link_libraries(fuzz_weights PUBLIC fuzz_json ${TORCH_LIBRARIES})
carve_fuzz_target(key_mapping fuzz_weights)

add_executable(carve_fuzz_make_seeds make_seeds.cpp)
target_include_directories(carve_fuzz_make_seeds PRIVATE ${LZ4_INCLUDE_DIR})
target_link_libraries(carve_fuzz_make_seeds PRIVATE fuzz_ros BZip2::BZip2 ${LZ4_LIBRARY})
