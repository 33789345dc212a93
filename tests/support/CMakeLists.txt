# tests/support — what the tests and the benchmarks share (built whenever either is on).
#
#   magcal_sim         seeded magnetometer (+ accelerometer: sim_imu.hpp) simulator with known
#                      ground truth
#   magcal_testserver  the magcald process harness (magcal/test_server.hpp: start/stop/kill the
#                      real binary, raw HTTP, Prometheus parser) and the latency summary
#                      (magcal/latency.hpp: the one percentile definition of tests/load and
#                      bench/load). Includes httplib.h and never Eigen.
#   magcal_itest       gtest helpers of the tests against the real magcald (integration_support.hpp)
#   magcal_test_data   where the real recordings are (magcal/test_data.hpp)
#   magcal_pg_cluster  a private PostgreSQL server for tests (magcal/pg_cluster.hpp)
add_library(magcal_sim STATIC src/sim.cpp src/sim_imu.cpp)
target_include_directories(magcal_sim PUBLIC include)
target_link_libraries(magcal_sim PUBLIC magcal_fit PRIVATE Eigen3::Eigen)

add_library(magcal_testserver STATIC src/test_server.cpp)
target_include_directories(magcal_testserver PUBLIC include)
target_link_libraries(magcal_testserver PUBLIC PkgConfig::HTTPLIB Threads::Threads)
target_compile_definitions(magcal_testserver PRIVATE MAGCALD_BINARY_PATH="$<TARGET_FILE:magcald>")

if(MAGCAL_BUILD_TESTS)
  add_library(magcal_itest INTERFACE)
  target_include_directories(magcal_itest INTERFACE itest)
  target_link_libraries(magcal_itest INTERFACE magcal_testserver magcal_sim
                        nlohmann_json::nlohmann_json GTest::gtest)
endif()

# magcal_test_data: where the real recordings are (magcal/test_data.hpp): tests/data first (the
# vendored, redistributable ones), then MAGCAL_SHARED_DATA_ROOT (../shared/data beside the clone).
get_filename_component(magcal_default_shared "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
set(MAGCAL_SHARED_DATA_ROOT "${magcal_default_shared}" CACHE PATH
    "Folder holding real/ and real9/ recordings beside the clone (../shared/data)")
add_library(magcal_test_data INTERFACE)
target_include_directories(magcal_test_data INTERFACE include)
target_compile_definitions(magcal_test_data INTERFACE
  MAGCAL_VENDORED_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
  MAGCAL_SHARED_DATA_DIR="${MAGCAL_SHARED_DATA_ROOT}")

# magcal_pg_cluster: a private PostgreSQL server for tests (include/magcal/pg_cluster.hpp).
add_library(magcal_pg_cluster STATIC src/pg_cluster.cpp)
target_include_directories(magcal_pg_cluster PUBLIC include)
target_link_libraries(magcal_pg_cluster PUBLIC PkgConfig::LIBPQ)

# One PostgreSQL server per ctest run: a fixture test starts it before the first test that needs
# it and another stops it after the last (also when tests failed). A test folder opts in with
# magcal_postgres_test_properties(<var>), which adds the fixture and the environment variable
# that tells the tests where the server is.
add_executable(pg_cluster src/pg_cluster_main.cpp)
target_link_libraries(pg_cluster PRIVATE magcal_pg_cluster)
set(MAGCAL_PG_CLUSTER_FILE ${CMAKE_BINARY_DIR}/pg-cluster.txt)
if(MAGCAL_BUILD_TESTS)
  add_test(NAME pg_cluster_start COMMAND pg_cluster start ${MAGCAL_PG_CLUSTER_FILE})
  set_tests_properties(pg_cluster_start PROPERTIES FIXTURES_SETUP postgres LABELS postgres
                       TIMEOUT 120)
  add_test(NAME pg_cluster_stop COMMAND pg_cluster stop ${MAGCAL_PG_CLUSTER_FILE})
  set_tests_properties(pg_cluster_stop PROPERTIES FIXTURES_CLEANUP postgres LABELS postgres
                       TIMEOUT 120)
  set(MAGCAL_POSTGRES_TEST_PROPERTIES FIXTURES_REQUIRED postgres
      ENVIRONMENT MAGCAL_TEST_PG_CLUSTER=${MAGCAL_PG_CLUSTER_FILE} CACHE INTERNAL
      "test properties of tests that use the shared PostgreSQL server")
endif()
