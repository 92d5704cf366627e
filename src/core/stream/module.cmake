# Streaming: keyframes, windows, alignment, outputs. Links carve_engine only for runner.h's
# Torch-free facade (NetworkWindowEngine); no Torch header is included here.
carve_add_module(stream DEPS carve_engine carve_dataset carve_geometry carve_common opencv_core
                 opencv_imgproc opencv_video)
file(GLOB _tests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/core/stream/*_test.cpp)
if(_tests)
  carve_add_test(carve_stream_test SOURCES ${_tests} DEPS carve_stream carve_eval)
endif()
carve_add_tool(carve_bench_stream SOURCES ${CARVE_SOURCE_DIR}/src/tools/bench_stream_main.cpp
               DEPS carve_stream)
