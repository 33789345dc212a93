# wire/ — the wire formats shared by the server and the client (library magcal_wire, namespace
# magcal::wire): the calibration document and every response body with to_json/from_json, the
# JSON and CSV sample parsers (the one CSV row grammar), RFC 3339 times, ids. Depends on fit/'s
# public headers and nlohmann-json only — no httplib, no SQLite, no Eigen — so api/ and cli/
# both link it.
add_library(magcal_wire src/wire.cpp src/csv.cpp src/responses.cpp)
target_include_directories(magcal_wire PUBLIC include)
target_link_libraries(magcal_wire PUBLIC magcal_fit nlohmann_json::nlohmann_json)
