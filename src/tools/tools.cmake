# Tools that drive several core modules (the single-module ones live in their module.cmake).
if(TARGET carve_stream AND TARGET carve_mapping AND TARGET carve_eval AND TARGET carve_dataset)
  carve_add_tool(carve_offline
    SOURCES ${CARVE_SOURCE_DIR}/src/tools/offline_main.cpp ${CARVE_SOURCE_DIR}/src/tools/offline_runner.cpp
    DEPS carve_stream carve_mapping carve_eval carve_dataset nlohmann_json::nlohmann_json)
  target_compile_definitions(carve_offline PRIVATE CARVE_SOURCE_DIR="${CARVE_SOURCE_DIR}")
endif()
