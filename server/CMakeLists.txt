# server/ — the magcald binary: flags, signals, readiness line; everything else is in magcal_api.
add_executable(magcald main.cpp)
target_link_libraries(magcald PRIVATE magcal_api magcal_storage magcal_auth Threads::Threads)
# Default dashboard location: the web helper builds into web/dist. Overridable with
# --web-root / MAGCAL_WEB_ROOT (the Docker image sets its own).
target_compile_definitions(magcald PRIVATE MAGCAL_DEFAULT_WEB_ROOT="${PROJECT_SOURCE_DIR}/web/dist")
