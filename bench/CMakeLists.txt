# Google Benchmark programs and the load driver. Not run by ctest; see bench/README.md.
add_subdirectory(fit)
add_subdirectory(drift)
add_subdirectory(api)
add_subdirectory(cli)
add_subdirectory(storage)
add_subdirectory(load)
