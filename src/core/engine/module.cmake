# The network on LibTorch. Torch stays inside this module: its public facade headers are
# Torch-free (window_prediction.h, safetensors.h, runner.h).
find_package(Torch REQUIRED)
carve_add_module(engine DEPS carve_geometry carve_common ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json
                 opencv_core opencv_imgproc opencv_imgcodecs)
foreach(_tool infer bench_engine)
  if(EXISTS ${CARVE_SOURCE_DIR}/src/tools/${_tool}_main.cpp)
    carve_add_tool(carve_${_tool} SOURCES ${CARVE_SOURCE_DIR}/src/tools/${_tool}_main.cpp DEPS carve_engine)
  endif()
endforeach()
file(GLOB _tests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/core/engine/*_test.cpp)
if(_tests)
  carve_add_test(carve_engine_test SOURCES ${_tests} DEPS carve_engine)
  # infer_end_to_end_test runs the real CLI, as users do.
  if(TARGET carve_engine_test AND TARGET carve_infer)
    target_compile_definitions(carve_engine_test PRIVATE CARVE_INFER_BINARY="$<TARGET_FILE:carve_infer>")
    add_dependencies(carve_engine_test carve_infer)
  endif()
endif()
