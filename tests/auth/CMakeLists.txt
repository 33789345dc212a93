# tests/auth — unit tests of magcal_auth (token parsing, SHA-256 vectors, decisions) and the access
# control of the real magcald against the route table.
add_executable(auth_test auth_test.cpp)
target_link_libraries(auth_test PRIVATE magcal_auth GTest::gtest_main)
gtest_discover_tests(auth_test PROPERTIES LABELS auth)  # one label: gtest_discover_tests splits lists (tests/crash)

# Through the real binary (the process harness of tests/support).
add_executable(auth_server_test auth_server_test.cpp)
target_link_libraries(auth_server_test PRIVATE magcal_itest magcal_api GTest::gtest_main)
add_dependencies(auth_server_test magcald)
gtest_discover_tests(auth_server_test DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120 LABELS auth)
