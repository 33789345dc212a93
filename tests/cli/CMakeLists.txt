# tests/cli — the real `magcal` binary: offline (fit, apply, usage, help) and against the real
# magcald (port 0, SQLite in a temp dir, via magcal_testserver from tests/support).
add_executable(cli_offline_test cli_offline_test.cpp)
target_link_libraries(cli_offline_test PRIVATE magcal_sim magcal_wire magcal_fit
                      nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(cli_offline_test PRIVATE MAGCAL_CLI_BINARY="$<TARGET_FILE:magcal>")
add_dependencies(cli_offline_test magcal)
gtest_discover_tests(cli_offline_test DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120 LABELS cli)

add_executable(cli_server_test cli_server_test.cpp)
target_link_libraries(cli_server_test PRIVATE magcal_testserver magcal_sim magcal_wire magcal_fit
                      nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(cli_server_test PRIVATE MAGCAL_CLI_BINARY="$<TARGET_FILE:magcal>")
add_dependencies(cli_server_test magcal magcald)
gtest_discover_tests(cli_server_test DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120 LABELS cli)  # one label: see tests/crash
