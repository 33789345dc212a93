# tests/fuzz — libFuzzer targets and their regression replay.
#
# Two builds use this folder:
#   * the normal build (any compiler): fuzz_regression_test replays every checked-in seed
#     (corpus/<target>/) and every crash input found so far (regressions/<target>/) through the
#     same target code as plain function calls — a gtest, run by ctest with the rest;
#   * the fuzz build (scripts/fuzz: clang, MAGCAL_FUZZ=ON, -fsanitize=fuzzer-no-link plus
#     MAGCAL_SANITIZE=address,undefined, in build/fuzz): one libFuzzer executable per target.
# When clang++ and libFuzzer are installed the normal build also registers `fuzz_short`, a bounded
# scripts/fuzz pass (label `fuzz`).
set(MAGCAL_FUZZ_TARGETS json_samples csv_samples request_validation fit)
set(fuzz_libs_json_samples magcal_api magcal_wire)
set(fuzz_libs_csv_samples magcal_wire)
set(fuzz_libs_request_validation magcal_api magcal_wire magcal_auth)
set(fuzz_libs_fit magcal_fit)

option(MAGCAL_FUZZ "Build the libFuzzer targets (clang only; scripts/fuzz sets it)" OFF)
if(MAGCAL_FUZZ)
  set(fuzz_executables)
  foreach(t ${MAGCAL_FUZZ_TARGETS})
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_link_libraries(fuzz_${t} PRIVATE ${fuzz_libs_${t}})
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    list(APPEND fuzz_executables fuzz_${t})
  endforeach()
  add_custom_target(fuzz_targets DEPENDS ${fuzz_executables})
endif()

# Regression replay: each target compiled once more with its own entry-point name.
set(replay_sources)
set(replay_libs)
foreach(t ${MAGCAL_FUZZ_TARGETS})
  set(wrapper ${CMAKE_CURRENT_BINARY_DIR}/replay_${t}.cpp)
  file(CONFIGURE OUTPUT ${wrapper} CONTENT
       "#define MAGCAL_FUZZ_ENTRY magcal_fuzz_${t}\n#include \"${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${t}.cpp\"\n")
  list(APPEND replay_sources ${wrapper})
  list(APPEND replay_libs ${fuzz_libs_${t}})
endforeach()
list(REMOVE_DUPLICATES replay_libs)
add_executable(fuzz_regression_test fuzz_regression_test.cpp ${replay_sources})
target_include_directories(fuzz_regression_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fuzz_regression_test PRIVATE ${replay_libs} GTest::gtest_main)
target_compile_definitions(fuzz_regression_test PRIVATE
  MAGCAL_FUZZ_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
gtest_discover_tests(fuzz_regression_test PROPERTIES LABELS fuzz)  # one label: see tests/crash

find_program(MAGCAL_CLANGXX clang++)
find_file(MAGCAL_LIBFUZZER libclang_rt.fuzzer-x86_64.a
          PATHS /usr/lib/llvm-14/lib/clang/14.0.6/lib/linux /usr/lib/llvm-14/lib/clang/14/lib/linux
          NO_DEFAULT_PATH)
if(MAGCAL_CLANGXX AND MAGCAL_LIBFUZZER AND NOT MAGCAL_FUZZ AND NOT MAGCAL_SANITIZE)
  # Builds build/fuzz on first use (long: 35 min measured on a 2-core machine shared with other
  # builds; incremental afterwards), then fuzzes each target 20 s.
  add_test(NAME fuzz_short
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/fuzz --seconds 20 --build-dir ${PROJECT_SOURCE_DIR}/build/fuzz)
  set_tests_properties(fuzz_short PROPERTIES LABELS "fuzz" TIMEOUT 1500 RUN_SERIAL TRUE)
else()
  message(STATUS "tests/fuzz: clang++/libFuzzer not found (or sanitizer/fuzz build): fuzz_short not registered")
endif()
