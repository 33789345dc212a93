# tests/load — bounded mixed load, RSS flatness and slow clients against the real magcald.
# Latency figures are printed (ctest -V / --output-on-failure), not asserted.
#
#   load_short     30 s mixed load (default ctest run)                    labels load
#   slow_clients   32 trickling connections vs normal requests (~5 s)     labels load
#   slow_clients_beyond_pool  16 tricklers on 8 threads (~5 s)            labels load
#   load_soak      180 s mixed load; only with `ctest -C Soak -L soak`    labels soak
# (CONFIGURATIONS Soak keeps the soak out of a plain `ctest` run.)
add_executable(load_test load_test.cpp)
target_link_libraries(load_test PRIVATE magcal_itest GTest::gtest_main)
add_dependencies(load_test magcald)

add_test(NAME load_short COMMAND load_test --gtest_filter=LoadTest.*)
set_tests_properties(load_short PROPERTIES ENVIRONMENT MAGCAL_LOAD_SECONDS=30 TIMEOUT 180
                     LABELS "load" RUN_SERIAL TRUE)
add_test(NAME slow_clients COMMAND load_test --gtest_filter=SlowClientTest.*)
set_tests_properties(slow_clients PROPERTIES TIMEOUT 120 LABELS "load" RUN_SERIAL TRUE)
# More slow clients than worker threads: the elastic worker pool must keep answering.
add_test(NAME slow_clients_beyond_pool COMMAND load_test --gtest_filter=SlowClientsBeyondPool.*)
set_tests_properties(slow_clients_beyond_pool PROPERTIES TIMEOUT 120 LABELS "load" RUN_SERIAL TRUE)
add_test(NAME load_soak COMMAND load_test --gtest_filter=LoadTest.* CONFIGURATIONS Soak)
set_tests_properties(load_soak PROPERTIES ENVIRONMENT MAGCAL_LOAD_SECONDS=180 TIMEOUT 600
                     LABELS "soak" RUN_SERIAL TRUE)
