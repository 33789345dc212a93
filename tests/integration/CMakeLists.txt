# tests/integration — the real magcald binary on port 0 with a real SQLite file, over HTTP,
# through the process harness of tests/support (magcal_testserver, magcal_itest).

# The harness's own tests (stand-in programs, no magcald needed).
add_executable(harness_test harness_test.cpp)
target_link_libraries(harness_test PRIVATE magcal_testserver GTest::gtest_main)
gtest_discover_tests(harness_test DISCOVERY_TIMEOUT 30 PROPERTIES LABELS integration)

# The docker files check needs no server: it keeps docker/ from rotting without a Docker engine.
add_executable(docker_files_test docker_files_test.cpp)
target_link_libraries(docker_files_test PRIVATE GTest::gtest_main)
target_compile_definitions(docker_files_test PRIVATE MAGCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(docker_files_test PRIVATE MAGCALD_BINARY_PATH="$<TARGET_FILE:magcald>")
gtest_discover_tests(docker_files_test DISCOVERY_TIMEOUT 30 PROPERTIES LABELS docker)

add_executable(integration_test
  api_roundtrip_test.cpp
  alignment_api_test.cpp
  bad_input_test.cpp
  header_limits_test.cpp
  lifecycle_test.cpp
  idempotency_test.cpp
  operational_test.cpp
  openapi_test.cpp
  thermal_test.cpp
  export_test.cpp
  export_imu_test.cpp
  stored_document_test.cpp
  # The targets' own formulas and readers, shared with tests/export (never copied).
  ${PROJECT_SOURCE_DIR}/tests/export/target_models.cpp
)
target_include_directories(integration_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/export)
# SQLite: stored_document_test damages a stored document in the server's database file.
target_link_libraries(integration_test PRIVATE magcal_itest magcal_wire magcal_export
                                               SQLite::SQLite3 GTest::gtest_main)
# The version the server writes in an export's header: export_imu_test renders the same file.
target_compile_definitions(integration_test PRIVATE MAGCALD_VERSION="${PROJECT_VERSION}")
# The tests start the binary: building the tests builds it. Each test starts its own magcald (a
# few ms), so tests can run in parallel under ctest -j.
add_dependencies(integration_test magcald)
gtest_discover_tests(integration_test DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120 LABELS integration)
