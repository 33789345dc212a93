# scripts/lib/npm_ci.sh — sourced by the scripts that install a pinned npm package set
# (web/build.sh, tests/openapi_lint/lint.sh).
#
# npm_ci_if_lock_changed: in the current folder, runs `npm ci` when node_modules is missing or was
# installed from another package-lock.json (a stamp file holds the lock's SHA-256), so repeated
# builds and test runs reuse node_modules. --ignore-scripts: none of our packages needs an install
# script (esbuild finds its platform binary package at run time), and npm 11 would skip them
# anyway; the same on every npm version. The caller serialises parallel callers (flock) and
# defines say().
npm_ci_if_lock_changed() {
  local lock_sum stamp=node_modules/.magcal-lock.sha256
  lock_sum=$(sha256sum package-lock.json | cut -d' ' -f1)
  if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$lock_sum" ]; then
    say "npm ci (node $(node --version), npm $(npm --version))"
    npm ci --no-audit --no-fund --ignore-scripts --loglevel=error >&2
    echo "$lock_sum" >"$stamp"
  fi
}
