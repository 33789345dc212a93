# Each folder registers its own tests (gtest_discover_tests or add_test).
# Real recordings: tests/data (vendored, licensed for redistribution) first, then
# MAGCAL_SHARED_DATA_ROOT (the project machines' ../shared/data, which also holds the recordings that
# cannot be shipped); see tests/data/README.md and tests/support/include/magcal/test_data.hpp.
# Tests of a recording found in neither skip with a message.
get_filename_component(magcal_default_shared "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
set(MAGCAL_SHARED_DATA_ROOT "${magcal_default_shared}" CACHE PATH
    "Folder holding real/ and real9/ recordings beside the clone (../shared/data)")
# Kept for tests that still name the real/ folder directly.
set(MAGCAL_SHARED_DATA "${MAGCAL_SHARED_DATA_ROOT}/real")
foreach(sub support fit drift export storage api integration cli e2e fuzz crash nginx auth load replicas)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
