# The ROS-free core: one static library per module (so Torch headers only cost the engine's
# translation units), gathered into the interface target carve_core.
find_package(Eigen3 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs video)
find_package(Threads REQUIRED)
if(CARVE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

set(CARVE_INCLUDE_DIR ${CARVE_SOURCE_DIR}/include)

# carve_add_module(NAME <module> [DEPS ...]): src/core/<module>/*.cpp -> carve_<module>.
function(carve_add_module name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB _srcs CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/src/core/${name}/*.cpp)
  if(NOT _srcs)  # header-only so far
    add_library(carve_${name} INTERFACE)
    target_include_directories(carve_${name} INTERFACE ${CARVE_INCLUDE_DIR})
    target_link_libraries(carve_${name} INTERFACE ${ARG_DEPS})
    return()
  endif()
  add_library(carve_${name} STATIC ${_srcs})
  target_include_directories(carve_${name} PUBLIC ${CARVE_INCLUDE_DIR}
                             PRIVATE ${CARVE_SOURCE_DIR}/src/core/${name})
  target_link_libraries(carve_${name} PUBLIC ${ARG_DEPS})
endfunction()

# carve_add_test(NAME <target> SOURCES ... DEPS ...): a gtest binary whose cases ctest counts.
function(carve_add_test name)
  if(NOT CARVE_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${CARVE_SOURCE_DIR}/test/support)
  target_compile_definitions(${name} PRIVATE CARVE_SOURCE_DIR="${CARVE_SOURCE_DIR}")
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES LABELS core)
endfunction()

# carve_add_tool(NAME <binary> SOURCES ... DEPS ...): a ROS-free CLI run via scripts/carve.
function(carve_add_tool name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  if(CARVE_WITH_ROS)
    install(TARGETS ${name} RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  endif()
endfunction()

# Modules, in dependency order. Each owns src/core/<module>/module.cmake.
# CARVE_SKIP_MODULES (a ;-list) leaves modules out of a local build, e.g. while one is mid-edit.
set(CARVE_SKIP_MODULES "" CACHE STRING "core modules to leave out of this build")
foreach(_module common geometry engine sim dataset stream loop mapping eval)
  if(_module IN_LIST CARVE_SKIP_MODULES)
    continue()
  endif()
  if(EXISTS ${CARVE_SOURCE_DIR}/src/core/${_module}/module.cmake)
    include(${CARVE_SOURCE_DIR}/src/core/${_module}/module.cmake)
  endif()
endforeach()

include(${CARVE_SOURCE_DIR}/src/tools/tools.cmake)

# The worker queue both nodelets use, under ThreadSanitizer (scripts/tsan runs the whole threaded
# core; this smoke keeps the build and the queue's tests honest in every run).
if(NOT CARVE_SANITIZE AND NOT CARVE_SANITIZE_THREAD)
  add_test(NAME tsan_worker_queue
           COMMAND ${CARVE_SOURCE_DIR}/scripts/tsan --filter "WorkerQueue*" carve_common_test)
  set_tests_properties(tsan_worker_queue PROPERTIES LABELS tsan TIMEOUT 900)
endif()

# The core must stay ROS-free (STYLE.md): fail the build if a ROS header creeps in.
add_test(NAME core_has_no_ros_includes
         COMMAND ${CARVE_SOURCE_DIR}/test/check_core_is_ros_free.sh ${CARVE_SOURCE_DIR})

if(CARVE_WITH_ROS)
  # Core modules the nodelets link (whichever exist in this checkout).
  set(CARVE_ROS_CORE_LIBS)
  foreach(_lib carve_stream carve_mapping carve_dataset carve_sim carve_engine carve_geometry carve_common)
    if(TARGET ${_lib})
      list(APPEND CARVE_ROS_CORE_LIBS ${_lib})
    endif()
  endforeach()
  carve_ros_build_ros_layer()
endif()
