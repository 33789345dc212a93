# tests/crash — SIGKILL crash safety and read-only database behaviour of the real magcald, on a
# SQLite file and on the run's PostgreSQL server (the /Postgres instances of the TEST_P suites).
# Uses the process harness of tests/support (magcal_testserver), its gtest helpers and the
# PostgreSQL test cluster.
add_executable(crash_test crash_safety_test.cpp backup_test.cpp)
target_link_libraries(crash_test PRIVATE magcal_itest magcal_pg_cluster SQLite::SQLite3
                      GTest::gtest_main)
add_dependencies(crash_test magcald)
# 20 SIGKILL rounds take ~20–40 s on 2 cores; RUN_SERIAL keeps other tests' CPU load from
# stretching the kill window into "no upload ever completes". scripts/sanitize runs label `crash`
# under ThreadSanitizer too. One label only: gtest_discover_tests splits a list value ("a;b")
# into separate property arguments, which lost the second label and RUN_SERIAL with it.
# Two discoveries of one binary: only the PostgreSQL instances need the run's PostgreSQL fixture
# (so a server that fails to start cannot hold back the SQLite rounds).
gtest_discover_tests(crash_test DISCOVERY_TIMEOUT 30 TEST_FILTER "-*/Postgres"
                     PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE LABELS crash)
gtest_discover_tests(crash_test DISCOVERY_TIMEOUT 30 TEST_FILTER "*/Postgres"
                     PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE LABELS crash
                     ${MAGCAL_POSTGRES_TEST_PROPERTIES})
