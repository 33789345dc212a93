# tests/drift — the drift and thermal analyses (fit/src/drift.cpp, fit/src/thermal.cpp): hand
# computations, seeded rates on simulated histories, simulated calibrations fitted with
# magcal::fit, and the real recordings. Pure computation, no server.
add_executable(magcal_drift_tests
  drift_test.cpp
  drift_rates_test.cpp
  thermal_test.cpp
  drift_sim_fit_test.cpp
  drift_real_test.cpp
  alignment_drift_test.cpp
)
target_link_libraries(magcal_drift_tests PRIVATE magcal_sim magcal_fit GTest::gtest_main)
# The real recordings: tests/data/real when vendored into the tree, else the shared folder.
target_compile_definitions(magcal_drift_tests PRIVATE
  MAGCAL_TREE_DATA="${PROJECT_SOURCE_DIR}/tests/data/real"
  MAGCAL_SHARED_DATA="${MAGCAL_SHARED_DATA}")
gtest_discover_tests(magcal_drift_tests DISCOVERY_TIMEOUT 30)
