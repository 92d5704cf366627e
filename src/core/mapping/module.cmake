find_package(octomap REQUIRED)
carve_add_module(mapping DEPS carve_geometry carve_common opencv_core ${OCTOMAP_LIBRARIES})
get_target_property(_type carve_mapping TYPE)
if(_type STREQUAL "INTERFACE_LIBRARY")
  target_include_directories(carve_mapping INTERFACE ${OCTOMAP_INCLUDE_DIRS})
else()
  target_include_directories(carve_mapping PUBLIC ${OCTOMAP_INCLUDE_DIRS})
endif()
# Tests and the benchmark read 7-Scenes through the dataset module (the library itself does not
# depend on it).
file(GLOB _tests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/core/mapping/*_test.cpp)
if(_tests)
  carve_add_test(carve_mapping_test SOURCES ${_tests} DEPS carve_mapping carve_dataset)
endif()
carve_add_tool(carve_bench_octomap SOURCES ${CARVE_SOURCE_DIR}/src/tools/bench_octomap_main.cpp
               DEPS carve_mapping carve_dataset)
