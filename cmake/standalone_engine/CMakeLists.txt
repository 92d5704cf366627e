# The engine built with nothing but LibTorch (>= 1.13) and nlohmann-json (header-only): no
# OpenCV, Eigen, OctoMap, PCL or ROS, for a GPU machine that has PyTorch and no package registry.
# Same sources as the normal build (src/core/engine/engine_net.cmake splits them); scripts/gpu_check
# configures, builds and runs it. Targets:
#   carve_engine_net            the network, weights, settings, TensorRunner (static library)
#   carve_infer                 `carve infer --inputs T ...` (no image decoding in this build)
#   carve_bench_engine          the engine benchmark (--perturb: realistic random weights)
#   carve_engine_parity_test    test/core/engine/vggt_parity_test.cpp (only where GTest is found)
# Configure:
#   cmake -S cmake/standalone_engine -B build/standalone_engine \
#         -DCMAKE_PREFIX_PATH="$(python3 -c 'import torch; print(torch.utils.cmake_prefix_path)')" \
#         [-DCARVE_JSON_INCLUDE_DIR=DIR]   # DIR/nlohmann/json.hpp, or DIR/json.hpp (a copied nlohmann/)
cmake_minimum_required(VERSION 3.16)
project(carve_engine_standalone CXX)

set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra)
# Every translation unit here is built without OpenCV (runner.h, preprocess.h, carve_infer).
add_compile_definitions(CARVE_NO_OPENCV)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

get_filename_component(_here "${CMAKE_CURRENT_LIST_DIR}" REALPATH)
get_filename_component(CARVE_SOURCE_DIR "${_here}/../.." ABSOLUTE)
set(CARVE_INCLUDE_DIR ${CARVE_SOURCE_DIR}/include)

find_package(Torch 1.13 REQUIRED)
message(STATUS "carve: LibTorch ${Torch_VERSION} from ${Torch_DIR}")
if(C10_CUDA_LIBRARY)
  message(STATUS "carve: this LibTorch has CUDA (${C10_CUDA_LIBRARY})")
endif()

# C++17 (the normal build's), or C++20 where LibTorch's headers demand it (PyTorch >= 2.12 does:
# "#error C++20 or later compatible compiler is required to use ATen/PyTorch").
set(CARVE_CXX_STANDARD "" CACHE STRING "C++ standard; empty: 17, or 20 where LibTorch demands it")
if(NOT CARVE_CXX_STANDARD)
  set(CARVE_CXX_STANDARD 17)
  foreach(_dir ${TORCH_INCLUDE_DIRS})
    foreach(_header ATen/ATen.h torch/all.h c10/macros/Macros.h)
      if(EXISTS "${_dir}/${_header}")
        file(STRINGS "${_dir}/${_header}" _needs_cxx20
             REGEX "C\\+\\+20 or later compatible compiler is required")
        if(_needs_cxx20)
          set(CARVE_CXX_STANDARD 20)
        endif()
      endif()
    endforeach()
  endforeach()
endif()
set(CMAKE_CXX_STANDARD ${CARVE_CXX_STANDARD})
set(CMAKE_CXX_STANDARD_REQUIRED ON)
message(STATUS "carve: C++${CMAKE_CXX_STANDARD}")

# nlohmann-json: CARVE_JSON_INCLUDE_DIR, else an installed package, else the header on the
# default paths. It is staged as ${CMAKE_BINARY_DIR}/json/nlohmann -> the folder holding
# json.hpp, so that only that folder (not e.g. all of /usr/include) joins the include path.
set(CARVE_JSON_INCLUDE_DIR "" CACHE PATH
    "a folder holding nlohmann/json.hpp, or the nlohmann folder itself (holding json.hpp)")
set(_json_dir "")
if(CARVE_JSON_INCLUDE_DIR)
  if(EXISTS "${CARVE_JSON_INCLUDE_DIR}/nlohmann/json.hpp")
    set(_json_dir "${CARVE_JSON_INCLUDE_DIR}/nlohmann")
  elseif(EXISTS "${CARVE_JSON_INCLUDE_DIR}/json.hpp")
    set(_json_dir "${CARVE_JSON_INCLUDE_DIR}")
  else()
    message(FATAL_ERROR "CARVE_JSON_INCLUDE_DIR '${CARVE_JSON_INCLUDE_DIR}' holds neither "
                        "nlohmann/json.hpp nor json.hpp")
  endif()
else()
  find_path(_json_parent nlohmann/json.hpp)
  if(_json_parent)
    set(_json_dir "${_json_parent}/nlohmann")
  else()
    message(FATAL_ERROR "nlohmann/json.hpp not found: pass -DCARVE_JSON_INCLUDE_DIR=DIR (a copy "
                        "of Debian's /usr/include/nlohmann folder will do)")
  endif()
endif()
get_filename_component(_json_dir "${_json_dir}" REALPATH)
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/json)
file(REMOVE ${CMAKE_BINARY_DIR}/json/nlohmann)
file(CREATE_LINK "${_json_dir}" ${CMAKE_BINARY_DIR}/json/nlohmann SYMBOLIC)
add_library(carve_json INTERFACE)
target_include_directories(carve_json SYSTEM INTERFACE ${CMAKE_BINARY_DIR}/json)
message(STATUS "carve: nlohmann/json.hpp from ${_json_dir}")

# carve/common's logging, the only non-header piece of the common module the engine uses (the
# module itself needs OpenCV and Eigen).
add_library(carve_engine_common STATIC ${CARVE_SOURCE_DIR}/src/core/common/log.cpp)
target_include_directories(carve_engine_common PUBLIC ${CARVE_INCLUDE_DIR})

include(${CARVE_SOURCE_DIR}/src/core/engine/engine_net.cmake)
carve_add_engine_net(DEPS carve_engine_common carve_json)

add_executable(carve_infer ${CARVE_SOURCE_DIR}/src/tools/infer_main.cpp)
target_link_libraries(carve_infer PRIVATE carve_engine_net)
add_executable(carve_bench_engine ${CARVE_SOURCE_DIR}/src/tools/bench_engine_main.cpp)
target_link_libraries(carve_bench_engine PRIVATE carve_engine_net)
carve_engine_cuda_memory_stats(carve_bench_engine)

# The engine parity test, where GTest is installed (a GPU machine usually lacks it; there
# scripts/gpu_check checks parity through carve_infer --compare alone). A LibTorch built with the
# old string ABI cannot link a system GTest.
option(CARVE_BUILD_TESTS "Build the engine parity test (needs GTest)" ON)
if(CARVE_BUILD_TESTS)
  find_package(GTest QUIET)
  if(NOT GTest_FOUND)
    message(STATUS "carve: GTest not found, no carve_engine_parity_test")
  elseif("${TORCH_CXX_FLAGS}" MATCHES "_GLIBCXX_USE_CXX11_ABI=0")
    message(STATUS "carve: LibTorch uses the pre-C++11 string ABI, GTest does not: no "
                   "carve_engine_parity_test")
  else()
    enable_testing()
    include(GoogleTest)
    add_executable(carve_engine_parity_test
                   ${CARVE_SOURCE_DIR}/test/core/engine/vggt_parity_test.cpp)
    target_include_directories(carve_engine_parity_test PRIVATE ${CARVE_SOURCE_DIR}/test/support)
    target_compile_definitions(carve_engine_parity_test PRIVATE
                               CARVE_SOURCE_DIR="${CARVE_SOURCE_DIR}")
    target_link_libraries(carve_engine_parity_test PRIVATE carve_engine_net GTest::gtest
                          GTest::gtest_main)
    gtest_discover_tests(carve_engine_parity_test DISCOVERY_TIMEOUT 120)
  endif()
endif()
