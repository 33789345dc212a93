# fit/ — the calibration engine. Eigen inside, plain std:: types at the boundary (magcal/fit.hpp).
add_library(magcal_fit
  src/names.cpp
  src/fit.cpp
  src/prepare.cpp
  src/polish.cpp
  src/model_choice.cpp
  src/coverage.cpp
  src/verdict.cpp
  src/series.cpp
  src/distributions.cpp
  src/drift.cpp
  src/thermal.cpp
  src/alignment.cpp
  src/alignment_static.cpp
  src/alignment_accel.cpp
  src/alignment_axis_map.cpp
  src/alignment_refine.cpp
  src/alignment_pass.cpp
  src/alignment_uncertainty.cpp
  src/alignment_moments.cpp
  src/alignment_joint.cpp
  src/imu_frame.cpp
)
target_include_directories(magcal_fit PUBLIC include)
target_link_libraries(magcal_fit PRIVATE Eigen3::Eigen)
# GCC 12 reports a false -Wmaybe-uninitialized inside Eigen 3.4's SelfAdjointEigenSolver
# (tridiagonalisation of fixed-size matrices); the warning is in Eigen, not in our code.
target_compile_options(magcal_fit PRIVATE -Wno-maybe-uninitialized)
# The engine never reads errno, so std::sqrt may be the single instruction instead of a test and
# a libm call for negative arguments in every pass over the samples (IEEE results are unchanged).
target_compile_options(magcal_fit PRIVATE -fno-math-errno)
# The alignment's full-data pass has a four-lane (AVX2) encoding chosen at run time; its 32-byte
# vector helpers are always inlined into the AVX2 function, so the compilers' note that such
# arguments are passed differently without AVX (-Wpsabi, GCC and Clang) concerns calls that never
# happen. No contraction into FMA there (GCC contracts by default wherever the target has FMA, as
# -march=native builds do): each lane must do the same IEEE operations in every encoding, so that
# the residuals and the selection do not depend on the processor.
set_source_files_properties(src/alignment_pass.cpp PROPERTIES COMPILE_OPTIONS
                            "-Wno-psabi;-ffp-contract=off")
