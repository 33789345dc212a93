# tests/storage — magcal_storage against real SQLite files in per-test temp folders and a real
# PostgreSQL server (the test run's shared one; pg_test.cpp also starts private ones to stop and
# restart). Contract tests run on both backends (TEST_P, see storage_test_support.hpp).
add_executable(storage_tests
  storage_test_support.cpp
  schema_test.cpp
  batches_test.cpp
  accel_test.cpp
  queries_test.cpp
  concurrency_test.cpp
  suits_test.cpp
  faults_test.cpp
  failing_vfs.cpp
  durability_test.cpp
  crash_test.cpp
  process_lock_test.cpp
  pg_test.cpp)
target_link_libraries(storage_tests PRIVATE magcal_storage magcal_pg_cluster SQLite::SQLite3
                      PkgConfig::LIBPQ GTest::gtest_main)
gtest_discover_tests(storage_tests PROPERTIES TIMEOUT 120 LABELS storage
                     ${MAGCAL_POSTGRES_TEST_PROPERTIES})
