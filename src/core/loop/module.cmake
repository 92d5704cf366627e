# Loop closure: revisit detection, loop measurement and the Sim(3) pose graph (Ceres).
# Debian: libceres-dev (scripts/install_deps). A plain-CMake engine build without Ceres leaves it out.
find_package(Ceres 2.0 QUIET)
if(NOT Ceres_FOUND)
  message(STATUS "carve: Ceres not found: the loop module (loop closure) is left out")
  return()
endif()
carve_add_module(loop DEPS carve_stream carve_geometry carve_common Ceres::ceres opencv_core
                 opencv_imgproc opencv_features2d opencv_calib3d)
file(GLOB _tests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/core/loop/*_test.cpp)
if(_tests)
  carve_add_test(carve_loop_test SOURCES ${_tests} DEPS carve_loop)
endif()
carve_add_tool(carve_bench_loop SOURCES ${CARVE_SOURCE_DIR}/src/tools/bench_loop_main.cpp
               DEPS carve_loop nlohmann_json::nlohmann_json)
# The bench's smoke (the full run, 100 to 10,000 windows, is a tool: README "Performance").
add_test(NAME tools_bench_loop_smoke COMMAND carve_bench_loop --sizes 100 --dense-max 0)
set_tests_properties(tools_bench_loop_smoke PROPERTIES LABELS tools TIMEOUT 120)
add_test(NAME tools_bench_loop_revisits_smoke
         COMMAND carve_bench_loop --revisits sim:frames=12,width=160,height=120 --naive-max 4)
set_tests_properties(tools_bench_loop_revisits_smoke PROPERTIES LABELS tools TIMEOUT 120)
