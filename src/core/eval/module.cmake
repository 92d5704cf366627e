carve_add_module(eval DEPS carve_geometry carve_common opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
file(GLOB _tests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/core/eval/*_test.cpp)
if(_tests)
  carve_add_test(carve_eval_test SOURCES ${_tests} DEPS carve_eval)
endif()
# The library already owns the target name carve_eval: the tool target is carve_eval_tool and
# its binary is named carve_eval (what scripts/carve eval runs).
if(EXISTS ${CARVE_SOURCE_DIR}/src/tools/eval_main.cpp)
  carve_add_tool(carve_eval_tool SOURCES ${CARVE_SOURCE_DIR}/src/tools/eval_main.cpp
                 DEPS carve_eval carve_dataset)
  set_target_properties(carve_eval_tool PROPERTIES OUTPUT_NAME carve_eval)
endif()
