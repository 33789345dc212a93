# bench/api — microbenchmarks of the request parsing in api/ (parse_bench: JSON upload bodies).
add_executable(parse_bench parse_bench.cpp)
target_link_libraries(parse_bench PRIVATE magcal_api benchmark::benchmark)
