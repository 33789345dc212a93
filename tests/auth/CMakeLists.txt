# tests/auth — unit tests of magcal_auth (token parsing, SHA-256 vectors, decisions, route roles).
if(NOT TARGET magcal_auth)
  # api/CMakeLists.txt normally adds api/auth; until it does, build it from here.
  add_subdirectory(${PROJECT_SOURCE_DIR}/api/auth ${CMAKE_BINARY_DIR}/api/auth)
endif()
add_executable(auth_test auth_test.cpp)
target_link_libraries(auth_test PRIVATE magcal_auth GTest::gtest_main)
gtest_discover_tests(auth_test PROPERTIES LABELS "auth;unit")
