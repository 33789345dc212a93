# Each folder registers its own tests (gtest_discover_tests or add_test).
# MAGCAL_SHARED_DATA: the real recordings; tests skip with a message where it is absent.
get_filename_component(MAGCAL_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data/real" ABSOLUTE)
foreach(sub support fit drift export storage api integration cli e2e fuzz crash nginx auth load replicas)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
