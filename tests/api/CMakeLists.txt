# tests/api — unit tests of the wire codec, request parsers, id validation, RFC 3339, problem
# mapping and the route table against api/openapi.json. No server is started here (the
# integration tests in tests/integration run the real binary).
add_executable(magcal_api_tests
  wire_test.cpp
  requests_test.cpp
  json_body_diff_test.cpp
  problem_test.cpp
  routes_test.cpp
  responses_test.cpp
  calibration_cache_test.cpp
  drift_point_cache_test.cpp)
target_link_libraries(magcal_api_tests PRIVATE magcal_api magcal_wire GTest::gtest_main)
gtest_discover_tests(magcal_api_tests DISCOVERY_TIMEOUT 30)
