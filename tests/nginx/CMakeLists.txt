# tests/nginx — Debian's nginx with docker/nginx/templates/magcald.conf.template in front of a real
# magcald: TLS round trip, redirect, body limit, chunked bodies, slow clients, rate limit.
# Skips (with a message) where nginx or openssl is not installed.
find_package(OpenSSL REQUIRED COMPONENTS SSL Crypto)
add_executable(nginx_test nginx_test.cpp)
target_link_libraries(nginx_test PRIVATE magcal_itest magcal_pg_cluster OpenSSL::SSL OpenSSL::Crypto
                      GTest::gtest_main)
target_compile_definitions(nginx_test PRIVATE MAGCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(nginx_test magcald)
gtest_discover_tests(nginx_test DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120 LABELS "nginx"
                     ${MAGCAL_POSTGRES_TEST_PROPERTIES})
