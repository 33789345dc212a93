cmake_minimum_required(VERSION 3.25)
project(magcald VERSION 0.1.0 LANGUAGES CXX)

# magcald — networked calibration service for MEMS magnetometers.
# Module boundaries (enforced by link dependencies, not just convention; docs/architecture.md):
#   fit/      numeric engine (Eigen)                 — no HTTP, no SQLite
#   export/   calibrations in firmware formats       — fit's public types only, no Eigen, no HTTP
#   storage/  SQLite / PostgreSQL persistence        — no HTTP, no Eigen
#   wire/     wire formats shared by api and cli     — no HTTP, no SQLite, no Eigen
#   auth/     bearer tokens and roles                — no HTTP, no SQLite, no Eigen
#   api/      HTTP routes → fit + storage            — httplib, never Eigen in the same TU
#   server/   the magcald binary (flags, signals, logging)
#   cli/      the magcal client command

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MAGCAL_BUILD_TESTS "Build the test suite" ON)
option(MAGCAL_BUILD_BENCH "Build the benchmarks" ON)
set(MAGCAL_SANITIZE "" CACHE STRING "Sanitizers: empty, address,undefined or thread")

add_compile_options(-Wall -Wextra -Werror)
if(MAGCAL_SANITIZE)
  add_compile_options(-fsanitize=${MAGCAL_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${MAGCAL_SANITIZE})
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# Debian's cpp-httplib 0.11.4 is a compiled shared library without a CMake package; its Cflags
# define CPPHTTPLIB_OPENSSL/ZLIB/BROTLI_SUPPORT, which every TU including httplib.h must see
# (class layouts differ otherwise). Linking PkgConfig::HTTPLIB carries those flags.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
# libpq (Debian libpq-dev): the PostgreSQL backend of storage/, and the PostgreSQL test harness.
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET GLOBAL libpq)

add_subdirectory(fit)
add_subdirectory(export)
add_subdirectory(storage)
add_subdirectory(wire)
add_subdirectory(auth)
add_subdirectory(api)
add_subdirectory(server)
add_subdirectory(cli)

if(MAGCAL_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
# tests/support (the simulator, the magcald process harness, latency statistics) serves both the
# tests and the benchmarks.
if(MAGCAL_BUILD_TESTS OR MAGCAL_BUILD_BENCH)
  add_subdirectory(tests/support)
endif()
if(MAGCAL_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(MAGCAL_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
