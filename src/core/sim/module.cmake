carve_add_module(sim DEPS carve_geometry carve_common opencv_core Threads::Threads)
file(GLOB _tests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/core/sim/*_test.cpp)
if(_tests)
  carve_add_test(carve_sim_test SOURCES ${_tests} DEPS carve_sim opencv_calib3d opencv_imgproc)
endif()
if(EXISTS ${CARVE_SOURCE_DIR}/src/tools/render_sim_main.cpp)
  carve_add_tool(carve_render_sim SOURCES ${CARVE_SOURCE_DIR}/src/tools/render_sim_main.cpp
                 DEPS carve_sim opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
endif()
