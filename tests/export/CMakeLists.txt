# tests/export — every export target against a re-implementation of that target's own formula and
# file reader (target_models.cpp); fast (no server, no disk but one temp tar for the suit test).
add_executable(export_test export_test.cpp suit_test.cpp target_models.cpp)
target_link_libraries(export_test PRIVATE magcal_export magcal_sim magcal_fit
                      nlohmann_json::nlohmann_json GTest::gtest_main)
gtest_discover_tests(export_test DISCOVERY_TIMEOUT 60)
