// fuzz_entry.hpp — lets one source be both a libFuzzer target and a regression-replay function.
//
// Built by scripts/fuzz (clang, -fsanitize=fuzzer) the entry point is LLVMFuzzerTestOneInput.
// Built into tests/fuzz/fuzz_regression_test (any compiler, plain gtest) each target is compiled
// with MAGCAL_FUZZ_ENTRY set to a distinct name, and the test replays the checked-in corpus and
// every crash input found so far through it.
//
// Oracles: a target returns normally for every input. A property violation (a round trip that is
// not exact, an accepted calibration with non-finite numbers, ...) calls fuzz_check_failed(),
// which aborts — libFuzzer records the input as a crash, and the regression test dies loudly.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#ifndef MAGCAL_FUZZ_ENTRY
#define MAGCAL_FUZZ_ENTRY LLVMFuzzerTestOneInput
#endif

[[noreturn]] inline void fuzz_check_failed(const char* what, const char* file, int line) {
  std::fprintf(stderr, "fuzz property violated at %s:%d: %s\n", file, line, what);
  std::abort();
}
#define FUZZ_CHECK(cond)                                       \
  do {                                                         \
    if (!(cond)) fuzz_check_failed(#cond, __FILE__, __LINE__); \
  } while (0)
