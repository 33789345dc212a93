# bench/load — bench_load, the HTTP load benchmark of magcald (see bench/load/README.md).
# Not run by ctest: it measures, it does not test. Uses the magcald process harness of
# tests/integration (magcal_testserver); defines it here when the tests are not configured.
if(NOT TARGET magcal_testserver)
  include(${PROJECT_SOURCE_DIR}/tests/integration/testserver.cmake)
endif()
add_executable(bench_load bench_load.cpp)
target_link_libraries(bench_load PRIVATE magcal_testserver nlohmann_json::nlohmann_json)
target_include_directories(bench_load PRIVATE ${PROJECT_SOURCE_DIR}/bench/include)
if(TARGET magcald)
  add_dependencies(bench_load magcald)
endif()
# --postgres starts a private PostgreSQL server through the test harness (tests on).
if(TARGET magcal_pg_cluster)
  target_link_libraries(bench_load PRIVATE magcal_pg_cluster)
  target_compile_definitions(bench_load PRIVATE MAGCAL_BENCH_POSTGRES)
endif()
