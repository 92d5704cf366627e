# The engine in two libraries, split by one list; src/core/engine/module.cmake (the normal build)
# and cmake/standalone_engine (the LibTorch-only build, scripts/gpu_check) both include this.
# - carve_engine_net: the network, its weights and settings, TensorRunner (tensors in, tensors
#   out). Needs LibTorch and nlohmann-json only, and is compiled with CARVE_NO_OPENCV, so a use
#   of the image facade in it fails to compile in every build, not only in the standalone one.
# - the image facade, CARVE_ENGINE_FACADE_SOURCES: preprocessing, Runner, cv::Mat outputs
#   (OpenCV). module.cmake builds it into carve_engine on top of carve_engine_net.
# A new src/core/engine/*.cpp joins carve_engine_net unless it is listed here.
set(CARVE_ENGINE_FACADE_SOURCES image_tensor.cpp preprocess.cpp runner.cpp)

# carve_add_engine_net(DEPS ...): carve_engine_net from src/core/engine/*.cpp less the facade.
# DEPS must provide carve/common's log.cpp and nlohmann-json; Torch is found by the caller.
function(carve_add_engine_net)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB _srcs CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/src/core/engine/*.cpp)
  foreach(_facade ${CARVE_ENGINE_FACADE_SOURCES})
    list(REMOVE_ITEM _srcs ${CARVE_SOURCE_DIR}/src/core/engine/${_facade})
  endforeach()
  add_library(carve_engine_net STATIC ${_srcs})
  target_include_directories(carve_engine_net PUBLIC ${CARVE_SOURCE_DIR}/include
                             PRIVATE ${CARVE_SOURCE_DIR}/src/core/engine)
  target_compile_definitions(carve_engine_net PRIVATE CARVE_NO_OPENCV)
  target_link_libraries(carve_engine_net PUBLIC ${ARG_DEPS} ${TORCH_LIBRARIES})
endfunction()

# carve_engine_cuda_memory_stats(<target>): defines CARVE_CUDA_MEMORY_STATS in <target> when this
# LibTorch has CUDA and its caching allocator's statistics compile and link here (their header
# moves between LibTorch versions: a LibTorch where they do not build just goes without).
function(carve_engine_cuda_memory_stats target)
  if(NOT C10_CUDA_LIBRARY)
    return()
  endif()
  include(CheckCXXSourceCompiles)
  set(CMAKE_REQUIRED_LIBRARIES ${TORCH_LIBRARIES})
  set(CMAKE_REQUIRED_FLAGS "${TORCH_CXX_FLAGS}")  # the standard: CMAKE_CXX_STANDARD (CMP0067)
  check_cxx_source_compiles([=[
#include <c10/cuda/CUDACachingAllocator.h>
#include <c10/cuda/CUDAFunctions.h>
int main() {
  const c10::DeviceIndex device = c10::cuda::current_device();
  c10::cuda::CUDACachingAllocator::resetPeakStats(device);
  const auto stats = c10::cuda::CUDACachingAllocator::getDeviceStats(device);
  return static_cast<int>(stats.allocated_bytes[0].peak + stats.reserved_bytes[0].peak);
}]=] CARVE_HAVE_CUDA_MEMORY_STATS)
  if(CARVE_HAVE_CUDA_MEMORY_STATS)
    target_compile_definitions(${target} PRIVATE CARVE_CUDA_MEMORY_STATS)
  endif()
endfunction()
