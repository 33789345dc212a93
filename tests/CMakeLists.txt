# Each folder registers its own tests (gtest_discover_tests or add_test); tests/support is added
# by the top CMakeLists (the benchmarks use it too).
# MAGCAL_SHARED_DATA: the real recordings; tests skip with a message where it is absent.
get_filename_component(MAGCAL_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data/real" ABSOLUTE)
add_subdirectory(fit)
add_subdirectory(drift)
add_subdirectory(export)
add_subdirectory(storage)
add_subdirectory(api)
add_subdirectory(integration)
add_subdirectory(cli)
add_subdirectory(e2e)
add_subdirectory(fuzz)
add_subdirectory(crash)
add_subdirectory(nginx)
add_subdirectory(auth)
add_subdirectory(load)
add_subdirectory(replicas)
