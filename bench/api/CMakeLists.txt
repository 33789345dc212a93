# bench/api — microbenchmarks of the request parsing in api/ (parse_bench: JSON upload bodies).
add_executable(parse_bench parse_bench.cpp)
target_link_libraries(parse_bench PRIVATE magcal_api benchmark::benchmark nlohmann_json::nlohmann_json)
target_include_directories(parse_bench PRIVATE ${PROJECT_SOURCE_DIR}/bench/include)
