# Each folder registers its own tests (gtest_discover_tests or add_test); tests/support is added
# by the top CMakeLists (the benchmarks use it too).
# Real recordings: tests/data (vendored, licensed for redistribution) first, then
# MAGCAL_SHARED_DATA_ROOT (defined in tests/support: the project machines' ../shared/data, which also
# holds the recordings that cannot be shipped); see tests/data/README.md and
# tests/support/include/magcal/test_data.hpp. Tests of a recording found in neither skip with a
# message. MAGCAL_SHARED_DATA is kept for tests that name the real/ folder directly.
set(MAGCAL_SHARED_DATA "${MAGCAL_SHARED_DATA_ROOT}/real")
add_subdirectory(fit)
add_subdirectory(drift)
add_subdirectory(export)
add_subdirectory(storage)
add_subdirectory(api)
add_subdirectory(integration)
add_subdirectory(openapi_lint)
add_subdirectory(cli)
add_subdirectory(e2e)
add_subdirectory(fuzz)
add_subdirectory(crash)
add_subdirectory(nginx)
add_subdirectory(auth)
add_subdirectory(load)
add_subdirectory(replicas)
