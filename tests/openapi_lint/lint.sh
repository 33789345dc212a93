#!/usr/bin/env bash
# tests/openapi_lint/lint.sh — api/openapi.json must lint clean: `redocly lint` with the
# repository's redocly.yaml reports no error and no warning (its exit status alone would let
# warnings through, so the JSON report's totals are checked).
#
# The linter is pinned in package.json + package-lock.json next to this script and installed with
# `npm ci` only when node_modules is missing or was installed from another package-lock.json (as
# web/build.sh does; serialised by a lock for parallel ctest runs). @redocly/cli 2.x needs
# Node.js 20.19+ (or 22.12+): on an older or missing node the test is skipped (exit 77) with the
# reason. Telemetry and update checks are off: the lint itself needs no network.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)

# shellcheck source=../../scripts/lib/npm_ci.sh
source "$root/scripts/lib/npm_ci.sh"
say() { echo "openapi_lint: $*" >&2; }
skip() {
  say "SKIPPED: $*"
  exit 77
}

command -v node >/dev/null && command -v npm >/dev/null ||
  skip "node and npm are needed (apt-get install nodejs npm)"
# The "engines" range of the pinned @redocly/cli: >=20.19 <21, or >=22.12.
node -e '
  const [major, minor] = process.versions.node.split(".").map(Number);
  process.exit((major === 20 && minor >= 19) || (major === 22 && minor >= 12) || major >= 23 ? 0 : 1);
' || skip "@redocly/cli needs Node.js 20.19+ or 22.12+, this is $(node --version)"

cd "$here"
exec 9>"$here/.install.lock"
flock 9
npm_ci_if_lock_changed
flock -u 9

export REDOCLY_TELEMETRY=off REDOCLY_SUPPRESS_UPDATE_NOTICE=true
cd "$root"
# Exit status 1 means "problems found": the report below says which.
report=$("$here/node_modules/.bin/redocly" lint \
  --config redocly.yaml --format=json api/openapi.json 2>/dev/null) || true
printf '%s' "$report" | node -e '
  let text = "";
  process.stdin.on("data", (chunk) => (text += chunk));
  process.stdin.on("end", () => {
    let report;
    try {
      report = JSON.parse(text);
    } catch (e) {
      console.error("openapi_lint: redocly gave no JSON report:\n" + text);
      process.exit(1);
    }
    for (const p of report.problems)
      console.error(`${p.severity} ${p.ruleId}: ${p.message} at ${p.location.map((l) => l.pointer).join(", ")}`);
    const { errors, warnings } = report.totals;
    console.log(`openapi_lint: redocly ${report.version}: ${errors} errors, ${warnings} warnings`);
    process.exit(errors + warnings === 0 ? 0 : 1);
  });
'
