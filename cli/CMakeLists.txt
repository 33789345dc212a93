# cli/ — the magcal client command.
#
# http.cpp is the only TU that includes httplib.h (needs PkgConfig::HTTPLIB's Cflags); no TU here
# includes Eigen: the CLI only sees fit/'s Eigen-free headers (fit.hpp, drift.hpp).
add_executable(magcal
  src/main.cpp
  src/args.cpp
  src/commands.cpp
  src/output.cpp
  src/apply_stream.cpp
  src/http.cpp
)
target_link_libraries(magcal PRIVATE magcal_fit magcal_json nlohmann_json::nlohmann_json
                      PkgConfig::HTTPLIB)
install(TARGETS magcal RUNTIME DESTINATION bin)
