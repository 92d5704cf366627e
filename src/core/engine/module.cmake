# The network on LibTorch. Torch stays inside this module: its public facade headers are
# Torch-free (window_prediction.h, safetensors.h, runner.h, tensor_runner.h).
# Two libraries (engine_net.cmake): carve_engine_net, the network on tensors (LibTorch and
# nlohmann-json only; cmake/standalone_engine builds it alone), and carve_engine, the image
# facade on top of it (OpenCV), which the rest of the core links.
find_package(Torch REQUIRED)
include(${CMAKE_CURRENT_LIST_DIR}/engine_net.cmake)
carve_add_engine_net(DEPS carve_common nlohmann_json::nlohmann_json)
list(TRANSFORM CARVE_ENGINE_FACADE_SOURCES PREPEND ${CARVE_SOURCE_DIR}/src/core/engine/
     OUTPUT_VARIABLE _facade_srcs)
add_library(carve_engine STATIC ${_facade_srcs})
target_include_directories(carve_engine PUBLIC ${CARVE_INCLUDE_DIR}
                           PRIVATE ${CARVE_SOURCE_DIR}/src/core/engine)
target_link_libraries(carve_engine PUBLIC carve_engine_net carve_geometry carve_common
                      opencv_core opencv_imgproc opencv_imgcodecs)

carve_add_tool(carve_infer SOURCES ${CARVE_SOURCE_DIR}/src/tools/infer_main.cpp DEPS carve_engine)
carve_add_tool(carve_bench_engine SOURCES ${CARVE_SOURCE_DIR}/src/tools/bench_engine_main.cpp
               DEPS carve_engine_net nlohmann_json::nlohmann_json)
target_compile_definitions(carve_bench_engine PRIVATE CARVE_NO_OPENCV)  # as in the standalone build
carve_engine_cuda_memory_stats(carve_bench_engine)
# The CPU kernels (softmax, attention tiles, linear, layer norm) against their baselines (Google
# Benchmark); a short run of each new kernel as a smoke test.
find_package(benchmark QUIET)
if(benchmark_FOUND)
  carve_add_tool(carve_bench_kernels SOURCES ${CARVE_SOURCE_DIR}/src/tools/bench_kernels_main.cpp
                 DEPS carve_engine_net benchmark::benchmark)
  add_test(NAME tools_bench_kernels_smoke
           COMMAND carve_bench_kernels --benchmark_min_time=0.01
                   --benchmark_filter=Softmax|GlobalAttention/bf16:1/chosen_tiles:1|MlpLinear/bf16:1/engine:1|LayerNorm.*engine:1)
  set_tests_properties(tools_bench_kernels_smoke PROPERTIES LABELS "core;tools" TIMEOUT 120)
endif()
# The bench's GEMM roof as a user runs it: the tiny fixture's config, --roof 512 and --roof 0.
add_test(NAME tools_bench_engine_roof
         COMMAND ${CARVE_SOURCE_DIR}/test/tools/bench_engine_roof_test.sh
                 $<TARGET_FILE:carve_bench_engine>)
set_tests_properties(tools_bench_engine_roof PROPERTIES LABELS "core;tools" TIMEOUT 120
                     SKIP_RETURN_CODE 77)

file(GLOB _tests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/core/engine/*_test.cpp)
if(_tests)
  carve_add_test(carve_engine_test SOURCES ${_tests} DEPS carve_engine)
  # infer_end_to_end_test runs the real CLI, as users do.
  if(TARGET carve_engine_test)
    target_compile_definitions(carve_engine_test PRIVATE CARVE_INFER_BINARY="$<TARGET_FILE:carve_infer>")
    add_dependencies(carve_engine_test carve_infer)
    # point_head_switch_test also runs the streaming layer without points; carve_stream comes
    # later in the module order (and a local build may leave it out): resolved at generate time.
    target_link_libraries(carve_engine_test PRIVATE $<TARGET_NAME_IF_EXISTS:carve_stream>)
    target_compile_definitions(carve_engine_test
                               PRIVATE $<$<TARGET_EXISTS:carve_stream>:CARVE_ENGINE_TEST_WITH_STREAM>)
  endif()
endif()

# The LibTorch-only build, configured, built and run by scripts/gpu_check as a user runs it on a
# GPU machine, here on the CPU with the tiny fixture and small shapes (a CI smoke; the first run
# builds the engine a second time, later runs reuse build/gpu_check).
if(NOT CARVE_SANITIZE AND NOT CARVE_SANITIZE_THREAD)
  # The json header through --json-include, as a GPU machine gets it (a copied folder).
  get_target_property(_json_include nlohmann_json::nlohmann_json INTERFACE_INCLUDE_DIRECTORIES)
  list(GET _json_include 0 _json_include)
  add_test(NAME gpu_check_cpu_quick
           COMMAND ${CARVE_SOURCE_DIR}/scripts/gpu_check --device cpu --quick
                   --torch-prefix ${Torch_DIR} --json-include ${_json_include}
                   --build-dir ${CMAKE_BINARY_DIR}/gpu_check)
  # 77: the fixture is absent outside CI (with CI=true gpu_check fails instead).
  set_tests_properties(gpu_check_cpu_quick PROPERTIES LABELS "core;gpu_check" TIMEOUT 1800
                       SKIP_RETURN_CODE 77)
endif()
