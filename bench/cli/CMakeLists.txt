# bench/cli — apply_bench: rows per second of `magcal apply` (CSV in, calibrated CSV out).
add_executable(apply_bench apply_bench.cpp)
target_link_libraries(apply_bench PRIVATE magcal_apply_stream benchmark::benchmark)
