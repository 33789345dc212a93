# Engine tests: simulator-based accuracy/verdict tests and the real recordings.
add_executable(fit_test fit_test.cpp verdict_test.cpp imu_frame_test.cpp)
target_link_libraries(fit_test PRIVATE magcal_sim magcal_fit GTest::gtest_main)
gtest_discover_tests(fit_test DISCOVERY_TIMEOUT 60)

# One test per recording (value-parameterised): tests/data first, then ../shared/data; a recording
# in neither skips with its name (magcal/test_data.hpp).
add_executable(fit_real_data_test real_data_test.cpp)
target_link_libraries(fit_real_data_test PRIVATE magcal_fit magcal_test_data GTest::gtest_main)
gtest_discover_tests(fit_real_data_test DISCOVERY_TIMEOUT 60)

# Joint magnetometer + accelerometer alignment: simulator accuracy/verdict tests and data/real9.
add_executable(fit_alignment_test alignment_test.cpp)
target_link_libraries(fit_alignment_test PRIVATE magcal_sim magcal_fit GTest::gtest_main)
target_compile_definitions(fit_alignment_test PRIVATE MAGCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(fit_alignment_test DISCOVERY_TIMEOUT 60)

# The alignment's full-data pass in each of its encodings against its contract (an internal of
# fit/src, hence the private include directory and Eigen).
add_executable(fit_alignment_pass_test alignment_pass_test.cpp)
target_include_directories(fit_alignment_pass_test PRIVATE ${PROJECT_SOURCE_DIR}/fit/src)
target_link_libraries(fit_alignment_pass_test PRIVATE magcal_sim magcal_fit Eigen3::Eigen
                      GTest::gtest_main)
gtest_discover_tests(fit_alignment_pass_test DISCOVERY_TIMEOUT 60)
