# tests/support — what the tests and the benchmarks share (built whenever either is on).
#
#   magcal_sim         seeded magnetometer simulator with known ground truth
#   magcal_testserver  the magcald process harness (magcal/test_server.hpp: start/stop/kill the
#                      real binary, raw HTTP, Prometheus parser) and the latency summary
#                      (magcal/latency.hpp: the one percentile definition of tests/load and
#                      bench/load). Includes httplib.h and never Eigen.
#   magcal_itest       gtest helpers of the tests against the real magcald (integration_support.hpp)
add_library(magcal_sim STATIC src/sim.cpp)
target_include_directories(magcal_sim PUBLIC include)
target_link_libraries(magcal_sim PUBLIC magcal_fit PRIVATE Eigen3::Eigen)

add_library(magcal_testserver STATIC src/test_server.cpp)
target_include_directories(magcal_testserver PUBLIC include)
target_link_libraries(magcal_testserver PUBLIC PkgConfig::HTTPLIB Threads::Threads)
target_compile_definitions(magcal_testserver PRIVATE MAGCALD_BINARY_PATH="$<TARGET_FILE:magcald>")

if(MAGCAL_BUILD_TESTS)
  add_library(magcal_itest INTERFACE)
  target_include_directories(magcal_itest INTERFACE itest)
  target_link_libraries(magcal_itest INTERFACE magcal_testserver magcal_sim
                        nlohmann_json::nlohmann_json GTest::gtest)
endif()
