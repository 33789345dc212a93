# Engine tests: simulator-based accuracy/verdict tests and the real recordings.
add_executable(fit_test fit_test.cpp)
target_link_libraries(fit_test PRIVATE magcal_sim magcal_fit GTest::gtest_main)
gtest_discover_tests(fit_test DISCOVERY_TIMEOUT 60)

add_executable(fit_real_data_test real_data_test.cpp)
target_link_libraries(fit_real_data_test PRIVATE magcal_fit GTest::gtest_main)
target_compile_definitions(fit_real_data_test PRIVATE MAGCAL_SHARED_DATA="${MAGCAL_SHARED_DATA}")
gtest_discover_tests(fit_real_data_test DISCOVERY_TIMEOUT 60)
