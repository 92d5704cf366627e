# The thin ROS layer: messages, the nodelet library, rostests. Included from CMakeLists.txt when
# catkin is found. Algorithms live in the core (cmake/core.cmake), never here.
find_package(PCL REQUIRED COMPONENTS common)  # "common" only: a bare find_package pulls VTK
# Debian has no octomap_msgs: use it when present, else our identical carve_ros/Octomap.
find_package(octomap_msgs QUIET)

add_message_files(DIRECTORY msg FILES Window.msg Octomap.msg MapCorrection.msg)
add_service_files(DIRECTORY srv FILES SaveMap.srv BoundingBoxQuery.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs sensor_msgs)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES carve_nodelets
  CATKIN_DEPENDS roscpp nodelet message_runtime std_msgs geometry_msgs sensor_msgs nav_msgs
                 visualization_msgs std_srvs)

# Built after the core (carve_ros_build_ros_layer is called at the end of core.cmake).
macro(carve_ros_build_ros_layer)
  file(GLOB _ros_srcs CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/src/ros/*.cpp)
  add_library(carve_nodelets SHARED ${_ros_srcs})
  target_include_directories(carve_nodelets PUBLIC ${CARVE_SOURCE_DIR}/include
                             SYSTEM PUBLIC ${catkin_INCLUDE_DIRS} ${PCL_INCLUDE_DIRS})
  target_link_libraries(carve_nodelets PUBLIC ${CARVE_ROS_CORE_LIBS} ${catkin_LIBRARIES}
                        ${PCL_LIBRARIES})
  if(octomap_msgs_FOUND)
    target_compile_definitions(carve_nodelets PUBLIC CARVE_HAVE_OCTOMAP_MSGS)
    target_include_directories(carve_nodelets SYSTEM PUBLIC ${octomap_msgs_INCLUDE_DIRS})
  endif()
  add_dependencies(carve_nodelets ${PROJECT_NAME}_generate_messages_cpp ${catkin_EXPORTED_TARGETS})
  # The map frame, loop closure and re-levelling (carve::loop::MapBuilder) need the loop module,
  # which needs Ceres (Debian libceres-dev, scripts/install_deps).
  if(NOT TARGET carve_loop)
    message(FATAL_ERROR "carve_ros: the nodelets need Ceres (libceres-dev) for the loop module")
  endif()
  target_link_libraries(carve_nodelets PUBLIC carve_loop)

  # ROS tools run through scripts/carve (they need ROS libraries, unlike src/tools).
  if(TARGET carve_dataset)
    add_executable(carve_make_bag ${CARVE_SOURCE_DIR}/src/ros_tools/make_bag_main.cpp)
    target_link_libraries(carve_make_bag PRIVATE carve_nodelets carve_dataset)
    install(TARGETS carve_make_bag RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  endif()

  # scripts/carve bench nodelet: a probe node and the script that launches it with a bag.
  add_executable(carve_latency_probe ${CARVE_SOURCE_DIR}/src/ros_tools/latency_probe_main.cpp)
  target_link_libraries(carve_latency_probe PRIVATE carve_nodelets)
  add_dependencies(carve_latency_probe ${PROJECT_NAME}_generate_messages_cpp)
  file(MAKE_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION})
  file(CREATE_LINK ${CARVE_SOURCE_DIR}/src/ros_tools/bench_nodelet.sh
       ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION}/carve_bench_nodelet SYMBOLIC)
  install(TARGETS carve_latency_probe RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  # scripts/carve soak: hours of a looping bag through both nodelets, RSS sampled.
  file(CREATE_LINK ${CARVE_SOURCE_DIR}/src/ros_tools/soak.py
       ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION}/carve_soak SYMBOLIC)
  install(PROGRAMS ${CARVE_SOURCE_DIR}/src/ros_tools/soak.py
          DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION} RENAME carve_soak)
  install(PROGRAMS ${CARVE_SOURCE_DIR}/src/ros_tools/bench_nodelet.sh
          DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION} RENAME carve_bench_nodelet)

  add_executable(carve_params_doc ${CARVE_SOURCE_DIR}/src/ros_tools/params_doc_main.cpp)
  target_link_libraries(carve_params_doc PRIVATE carve_nodelets)

  install(TARGETS carve_nodelets
          LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
  install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  install(DIRECTORY launch config DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

  # ROS-layer unit tests (no master) and rostests. rostests run via ctest, like the gtests, so
  # one `ctest` run reports every test.
  if(CARVE_BUILD_TESTS)
    file(GLOB _ros_tests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/ros/*_test.cpp)
    if(_ros_tests)
      carve_add_test(carve_ros_test SOURCES ${_ros_tests} DEPS carve_nodelets)
    endif()
    # The tools end to end, as a user runs them (offline -> eval, make-bag -> rosbag info).
    add_test(NAME tools_offline_eval_make_bag COMMAND ${CARVE_SOURCE_DIR}/test/tools/offline_eval_test.sh)
    set_tests_properties(tools_offline_eval_make_bag PROPERTIES LABELS tools TIMEOUT 600)
    add_test(NAME tools_bench_nodelet COMMAND ${CARVE_SOURCE_DIR}/test/tools/bench_nodelet_test.sh)
    set_tests_properties(tools_bench_nodelet PROPERTIES LABELS tools TIMEOUT 600)
    add_test(NAME tools_soak_smoke COMMAND ${CARVE_SOURCE_DIR}/test/tools/soak_smoke_test.sh)
    set_tests_properties(tools_soak_smoke PROPERTIES LABELS tools TIMEOUT 300)
    # libFuzzer harnesses (test/fuzz: clang-15, ASan + UBSan, own build in build/fuzz): 10 s of
    # each target from its seed corpus, so they keep building and running. 77: clang-15 absent.
    add_test(NAME fuzz_smoke COMMAND ${CARVE_SOURCE_DIR}/scripts/fuzz all --seconds 10)
    set_tests_properties(fuzz_smoke PROPERTIES LABELS fuzz TIMEOUT 900 SKIP_RETURN_CODE 77)
    file(GLOB _rostests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/rostest/*.test)
    foreach(_rostest ${_rostests})
      get_filename_component(_name ${_rostest} NAME_WE)
      add_test(NAME rostest_${_name}
               COMMAND ${CARVE_SOURCE_DIR}/test/rostest/run_rostest.sh ${_rostest})
      set_tests_properties(rostest_${_name} PROPERTIES LABELS rostest TIMEOUT 600)
    endforeach()
  endif()
endmacro()
