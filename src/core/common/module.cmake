carve_add_module(common DEPS Threads::Threads Eigen3::Eigen opencv_core opencv_imgproc opencv_imgcodecs)
file(GLOB _tests CONFIGURE_DEPENDS ${CARVE_SOURCE_DIR}/test/core/common/*_test.cpp)
carve_add_test(carve_common_test SOURCES ${_tests} DEPS carve_common)
