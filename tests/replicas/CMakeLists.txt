# tests/replicas — two real magcald replicas on one real PostgreSQL server: coherence, concurrent
# uploads, SIGKILL of a replica and a crash-restart of the server under load, a replica started
# before the server. Uses the process harness of tests/support (magcal_itest) and the run's
# PostgreSQL fixture; the fault tests start private servers of their own.
add_executable(replicas_test replicas_test.cpp)
target_link_libraries(replicas_test PRIVATE magcal_itest magcal_pg_cluster GTest::gtest_main)
add_dependencies(replicas_test magcald)
gtest_discover_tests(replicas_test DISCOVERY_TIMEOUT 30
                     PROPERTIES TIMEOUT 300 LABELS replicas ${MAGCAL_POSTGRES_TEST_PROPERTIES})
