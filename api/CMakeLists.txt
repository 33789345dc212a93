# api/ — HTTP routes mapping requests to fit/ and storage/ (library magcal_api): request parsing,
# problem mapping, the route table and its access check, the route handlers and the upload
# pipeline (httplib-free TUs), plus http_server.cpp and bounded_server.cpp, the only TUs that
# include httplib.h.
# Uses the wire formats (wire/) and the token check (auth/).

# The OpenAPI document is embedded at build time so the binary is self-contained.
set(MAGCAL_OPENAPI_SOURCE ${CMAKE_CURRENT_SOURCE_DIR}/openapi.json)
set(MAGCAL_OPENAPI_CPP ${CMAKE_CURRENT_BINARY_DIR}/openapi_embedded.cpp)
add_custom_command(
  OUTPUT ${MAGCAL_OPENAPI_CPP}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${MAGCAL_OPENAPI_SOURCE} -DOUTPUT=${MAGCAL_OPENAPI_CPP}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  DEPENDS ${MAGCAL_OPENAPI_SOURCE} ${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake
  COMMENT "Embedding api/openapi.json")

add_library(magcal_api
  src/access.cpp
  src/problem.cpp
  src/requests.cpp
  src/routes.cpp
  src/metrics.cpp
  src/calibration_cache.cpp
  src/drift_point_cache.cpp
  src/replies.cpp
  src/upload.cpp
  src/idempotency.cpp
  src/operations.cpp
  src/devices.cpp
  src/suits.cpp
  src/drift.cpp
  src/selection.cpp
  src/exports.cpp
  src/service.cpp
  src/http_server.cpp
  src/bounded_server.cpp
  ${MAGCAL_OPENAPI_CPP})
target_include_directories(magcal_api PUBLIC include)
target_link_libraries(magcal_api
  PUBLIC magcal_wire magcal_fit magcal_storage magcal_auth
  PRIVATE magcal_export PkgConfig::HTTPLIB Threads::Threads)
target_compile_definitions(magcal_api PRIVATE
  MAGCAL_OPENAPI_PATH="${MAGCAL_OPENAPI_SOURCE}"
  MAGCALD_VERSION="${PROJECT_VERSION}")
