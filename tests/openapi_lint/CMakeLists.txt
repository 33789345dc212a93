# tests/openapi_lint — api/openapi.json lints clean with the pinned @redocly/cli (lint.sh: npm ci
# when the lock changed, then no error and no warning). Skipped (77) without a recent enough node.
add_test(NAME openapi_lint COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/lint.sh)
set_tests_properties(openapi_lint PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120 LABELS "openapi")
