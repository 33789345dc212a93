# bench/storage — bench_storage: durable inserts per second of the storage layer alone.
add_executable(bench_storage bench_storage.cpp)
target_link_libraries(bench_storage PRIVATE magcal_storage benchmark::benchmark)
