# tests/storage — magcal_storage against real SQLite files in per-test temp folders.
add_executable(storage_tests
  storage_test_support.cpp
  schema_test.cpp
  batches_test.cpp
  queries_test.cpp
  concurrency_test.cpp
  suits_test.cpp
  faults_test.cpp
  failing_vfs.cpp
  durability_test.cpp
  crash_test.cpp)
target_link_libraries(storage_tests PRIVATE magcal_storage SQLite::SQLite3 GTest::gtest_main)
gtest_discover_tests(storage_tests PROPERTIES TIMEOUT 120 LABELS storage)
