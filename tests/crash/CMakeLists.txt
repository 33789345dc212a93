# tests/crash — SIGKILL crash safety and read-only database behaviour of the real magcald
# (issue 5 §3). Uses the integration harness (magcal_testserver) and its gtest helpers.
if(NOT TARGET magcald OR NOT TARGET magcal_testserver)
  message(STATUS "tests/crash: magcald or magcal_testserver missing — crash tests not registered")
  return()
endif()
add_executable(crash_test crash_safety_test.cpp backup_test.cpp)
target_include_directories(crash_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
target_link_libraries(crash_test PRIVATE magcal_testserver magcal_sim SQLite::SQLite3
                      nlohmann_json::nlohmann_json GTest::gtest_main)
add_dependencies(crash_test magcald)
# 20 SIGKILL rounds take ~20–40 s on 2 cores; RUN_SERIAL keeps other tests' CPU load from
# stretching the kill window into "no upload ever completes". scripts/sanitize runs label `crash`
# under ThreadSanitizer too. One label only: gtest_discover_tests splits a list value ("a;b")
# into separate property arguments, which lost the second label and RUN_SERIAL with it.
gtest_discover_tests(crash_test DISCOVERY_TIMEOUT 30
                     PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE LABELS crash)
