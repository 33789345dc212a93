# Defines magcal_testserver (the magcald process harness; see include/magcal/test_server.hpp).
# Included from tests/integration/CMakeLists.txt and, when the tests are off, from bench/load.
add_library(magcal_testserver STATIC ${CMAKE_CURRENT_LIST_DIR}/src/test_server.cpp)
target_include_directories(magcal_testserver PUBLIC ${CMAKE_CURRENT_LIST_DIR}/include)
target_link_libraries(magcal_testserver PUBLIC PkgConfig::HTTPLIB Threads::Threads)
if(TARGET magcald)
  target_compile_definitions(magcal_testserver PRIVATE MAGCALD_BINARY_PATH="$<TARGET_FILE:magcald>")
endif()
