# Drift and thermal analyses: analyse_drift and fit_thermal over windows of 10 … 1,000 calibrations.
add_executable(drift_bench drift_bench.cpp)
target_link_libraries(drift_bench PRIVATE magcal_fit benchmark::benchmark)
