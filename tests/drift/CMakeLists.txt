# tests/drift — unit tests of the drift math (fit/src/drift.cpp). Pure computation, no server.
add_executable(magcal_drift_tests drift_test.cpp)
target_link_libraries(magcal_drift_tests PRIVATE magcal_fit GTest::gtest_main)
gtest_discover_tests(magcal_drift_tests DISCOVERY_TIMEOUT 30)
