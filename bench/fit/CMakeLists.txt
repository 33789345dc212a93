# Engine benchmark: the whole fit (auto model, robust IRLS, covariance, coverage) per N.
add_executable(fit_bench fit_bench.cpp)
target_link_libraries(fit_bench PRIVATE magcal_sim magcal_fit benchmark::benchmark)
