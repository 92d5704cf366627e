# Tools that drive several core modules (the single-module ones live in their module.cmake).
if(TARGET carve_stream AND TARGET carve_mapping AND TARGET carve_eval AND TARGET carve_dataset
   AND TARGET carve_loop)
  carve_add_tool(carve_offline
    SOURCES ${CARVE_SOURCE_DIR}/src/tools/offline_main.cpp ${CARVE_SOURCE_DIR}/src/tools/offline_runner.cpp
    DEPS carve_stream carve_mapping carve_eval carve_dataset carve_loop nlohmann_json::nlohmann_json)
  target_compile_definitions(carve_offline PRIVATE CARVE_SOURCE_DIR="${CARVE_SOURCE_DIR}")
endif()
if(TARGET carve_offline)
  # Loop closure as users run it: built-in orbit / line and ../shared's 7-Scenes (issue #12).
  add_test(NAME tools_loop_closure COMMAND ${CARVE_SOURCE_DIR}/test/tools/loop_closure_test.sh)
  set_tests_properties(tools_loop_closure PROPERTIES LABELS tools TIMEOUT 900 SKIP_RETURN_CODE 77)
endif()
