#!/usr/bin/env bash
# tests/e2e/run.sh MAGCALD WEB_DIR — the dashboard's end-to-end test, as ctest runs it.
#
# Builds the dashboard (web/build.sh: npm ci when needed, tsc, esbuild), makes sure Debian's
# Chromium is there (apt-get install -y chromium when root and it is missing), then runs
# dashboard.e2e.mjs: a real magcald on 127.0.0.1:0 with a temp SQLite file, seeded over the API,
# driven in headless Chromium by playwright-core. Exit 77 = skipped (ctest SKIP_RETURN_CODE) with
# the reason on stdout: Chromium cannot be installed or launched. Any other failure fails.
set -euo pipefail
readonly SKIP=77
magcald=${1:?usage: run.sh MAGCALD WEB_DIR}
web=${2:?usage: run.sh MAGCALD WEB_DIR}
here=$(cd "$(dirname "$0")" && pwd)
chromium=${MAGCAL_CHROMIUM:-/usr/bin/chromium}

dist=$("$web/build.sh" | tail -n 1)

if [ ! -x "$chromium" ] && [ "${MAGCAL_E2E_NO_APT:-0}" != 1 ] && [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
  echo "e2e: $chromium missing: apt-get install -y chromium"
  export DEBIAN_FRONTEND=noninteractive
  { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium; } >/dev/null 2>&1 \
    || echo "e2e: apt-get install chromium failed"
fi
if [ ! -x "$chromium" ]; then
  echo "SKIP: Chromium is not installed at $chromium and could not be installed (apt-get install chromium); the dashboard e2e test did not run"
  exit $SKIP
fi

exec node "$here/dashboard.e2e.mjs" --magcald "$magcald" --dist "$dist" --web "$web" --chromium "$chromium"
