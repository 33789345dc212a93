# cli/ — the magcal client command.
#
# http.cpp is the only TU that includes httplib.h (needs PkgConfig::HTTPLIB's Cflags); no TU here
# includes Eigen: the CLI only sees fit/'s Eigen-free headers (fit.hpp, drift.hpp).
# The apply stream is a library of its own so bench/cli measures exactly what `magcal apply` runs.
add_library(magcal_apply_stream src/apply_stream.cpp)
target_include_directories(magcal_apply_stream PUBLIC src)
target_link_libraries(magcal_apply_stream PUBLIC magcal_fit magcal_wire)

add_executable(magcal
  src/main.cpp
  src/args.cpp
  src/commands.cpp
  src/output.cpp
  src/http.cpp
)
# magcal_auth for SHA-256 only: the default Idempotency-Key is a digest of the request.
target_link_libraries(magcal PRIVATE magcal_apply_stream magcal_fit magcal_wire magcal_auth
                      nlohmann_json::nlohmann_json PkgConfig::HTTPLIB)
install(TARGETS magcal RUNTIME DESTINATION bin)
