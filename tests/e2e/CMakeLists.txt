# tests/e2e — the dashboard in headless Chromium against a real magcald.
# run.sh builds web/ itself (web/build.sh), so the test never runs against a stale bundle; it
# exits 77 (reported by ctest as skipped, with the reason in the output) where Chromium cannot be
# installed or launched. Screenshots: <repo>/test-artifacts/e2e/.
add_test(NAME dashboard_e2e
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run.sh $<TARGET_FILE:magcald> ${PROJECT_SOURCE_DIR}/web)
set_tests_properties(dashboard_e2e PROPERTIES
  SKIP_RETURN_CODE 77
  TIMEOUT 600
  LABELS "e2e;web"
  # npm ci and the bundle write into web/: one dashboard build at a time.
  RESOURCE_LOCK magcal_web_build)
