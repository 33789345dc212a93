# tests/replicas — two real magcald replicas on one real PostgreSQL server: coherence, concurrent
# uploads, SIGKILL of a replica and a crash-restart of the server under load, a replica started
# before the server. Uses the integration harness (magcal_testserver) and the run's PostgreSQL
# fixture; the fault tests start private servers of their own.
if(NOT TARGET magcald OR NOT TARGET magcal_testserver)
  message(STATUS "tests/replicas: magcald or magcal_testserver missing — replica tests not registered")
  return()
endif()
add_executable(replicas_test replicas_test.cpp)
target_include_directories(replicas_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
target_link_libraries(replicas_test PRIVATE magcal_testserver magcal_sim magcal_pg_cluster
                      nlohmann_json::nlohmann_json GTest::gtest_main)
add_dependencies(replicas_test magcald)
gtest_discover_tests(replicas_test DISCOVERY_TIMEOUT 30
                     PROPERTIES TIMEOUT 300 LABELS replicas ${MAGCAL_POSTGRES_TEST_PROPERTIES})
