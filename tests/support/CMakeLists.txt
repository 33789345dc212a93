# magcal_sim: seeded magnetometer simulator with known ground truth (tests and benches).
add_library(magcal_sim STATIC src/sim.cpp)
target_include_directories(magcal_sim PUBLIC include)
target_link_libraries(magcal_sim PUBLIC magcal_fit PRIVATE Eigen3::Eigen)

# magcal_test_data: where the real recordings are (magcal/test_data.hpp): tests/data first (the
# vendored, redistributable ones), then MAGCAL_SHARED_DATA_ROOT (../shared/data beside the clone).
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
add_test(NAME pg_cluster_start COMMAND pg_cluster start ${MAGCAL_PG_CLUSTER_FILE})
set_tests_properties(pg_cluster_start PROPERTIES FIXTURES_SETUP postgres LABELS postgres
                     TIMEOUT 120)
add_test(NAME pg_cluster_stop COMMAND pg_cluster stop ${MAGCAL_PG_CLUSTER_FILE})
set_tests_properties(pg_cluster_stop PROPERTIES FIXTURES_CLEANUP postgres LABELS postgres
                     TIMEOUT 120)
set(MAGCAL_POSTGRES_TEST_PROPERTIES FIXTURES_REQUIRED postgres
    ENVIRONMENT MAGCAL_TEST_PG_CLUSTER=${MAGCAL_PG_CLUSTER_FILE} CACHE INTERNAL
    "test properties of tests that use the shared PostgreSQL server")
