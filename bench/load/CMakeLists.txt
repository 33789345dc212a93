# bench/load — bench_load, the HTTP load benchmark of magcald (see bench/load/README.md).
# Not run by ctest: it measures, it does not test. Starts the real magcald through the process
# harness of tests/support (magcal_testserver), whose latency summary tests/load uses too.
add_executable(bench_load bench_load.cpp)
target_link_libraries(bench_load PRIVATE magcal_testserver nlohmann_json::nlohmann_json)
target_include_directories(bench_load PRIVATE ${PROJECT_SOURCE_DIR}/bench/include)
add_dependencies(bench_load magcald)
# --postgres starts a private PostgreSQL server through the test harness of tests/support.
target_link_libraries(bench_load PRIVATE magcal_pg_cluster)
