#!/usr/bin/env bash
# web/build.sh — build the dashboard into web/dist (served by magcald at /).
#
# Needs Node.js >= 18 and npm (Debian 12's nodejs 18 + npm 9 work, as does Node 20 + npm 11): the
# tools are chosen for both (esbuild 0.28, TypeScript 5.9, playwright-core 1.61 all declare
# node >= 18). Where node/npm are missing and we are root on Debian, they are installed with
# apt-get (set MAGCAL_WEB_NO_APT=1 to forbid that); otherwise the script stops with a clear message.
# Runs `npm ci` when node_modules is missing or was installed from another package-lock.json,
# type-checks (tsc --noEmit), then bundles (build.mjs). Serialised by a lock so that parallel
# callers (ctest, scripts/run) do not build over each other. Prints the dist path last.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
readonly MIN_NODE_MAJOR=18

# shellcheck source=../scripts/lib/npm_ci.sh
source "$here/../scripts/lib/npm_ci.sh"
say() { echo "web/build.sh: $*" >&2; }

install_node() {
  if [ "${MAGCAL_WEB_NO_APT:-0}" = 1 ] || ! command -v apt-get >/dev/null; then
    return 1
  fi
  local sudo=
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || return 1
    sudo=sudo
  fi
  say "node/npm missing: installing Debian's nodejs and npm"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq && $sudo apt-get install -y -qq --no-install-recommends nodejs npm >&2
}

if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
  install_node || { say "ERROR: Node.js >= $MIN_NODE_MAJOR and npm are needed to build the dashboard (apt-get install nodejs npm)"; exit 2; }
fi
node_major=$(node -p 'process.versions.node.split(".")[0]')
if [ "$node_major" -lt "$MIN_NODE_MAJOR" ]; then
  say "ERROR: Node.js $(node --version) is too old; need >= $MIN_NODE_MAJOR"
  exit 2
fi

cd "$here"
exec 9>"$here/.build.lock"
flock 9

npm_ci_if_lock_changed

npx --no-install tsc --noEmit -p . >&2
node build.mjs >&2
echo "$here/dist"
