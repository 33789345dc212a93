# scripts/lib/skips.sh — sourced by scripts/test and scripts/sanitize: make skipped tests loud.
#
# ctest counts a skipped test (gtest's GTEST_SKIP, matched by gtest_discover_tests'
# SKIP_REGULAR_EXPRESSION; or a SKIP_RETURN_CODE such as the dashboard e2e's 77) as "passed" in its
# "100% tests passed" line. report_skips reads the JUnit file ctest wrote (--output-junit) and
#   * prints every skipped test with the reason it printed (the line after gtest's "Skipped", or a
#     line starting "SKIP:"), under a banner, so a skip is never silent;
#   * returns 1 when MAGCAL_REQUIRE_ALL=1 (CI: .ci/run sets it) and anything was skipped, so a green
#     CI means every registered test ran.
#
# Usage: report_skips JUNIT_FILE WHO   (WHO prefixes the messages, e.g. "scripts/test")
report_skips() {
  local junit=$1 who=$2
  if [ ! -s "$junit" ]; then
    echo "$who: no ctest JUnit report at $junit: cannot tell whether tests were skipped" >&2
    [ "${MAGCAL_REQUIRE_ALL:-0}" = 1 ] && return 1
    return 0
  fi
  local skipped
  skipped=$(awk '
    function unxml(s) { gsub(/&lt;/, "<", s); gsub(/&gt;/, ">", s); gsub(/&quot;/, "\"", s);
                        gsub(/&apos;/, "\047", s); gsub(/&amp;/, "\\&", s); return s }
    /<testcase / {
      name = $0; sub(/.*<testcase name="/, "", name); sub(/".*/, "", name)
      notrun = ($0 ~ /status="notrun"/); inout = 0; reason = ""; after_skipped = 0; next
    }
    notrun && /<system-out>/ { inout = 1; sub(/.*<system-out>/, "") }
    notrun && inout {
      line = $0; done = sub(/<\/system-out>.*/, "", line)
      if (reason == "") {
        if (after_skipped && line != "") reason = line
        else if (line ~ /^SKIP: /) reason = substr(line, 7)
        after_skipped = (line ~ /: Skipped$/)
      }
      if (done) inout = 0
    }
    notrun && /<\/testcase>/ {
      if (reason == "") reason = "(no reason printed)"
      print "  " unxml(name) " — " unxml(reason); notrun = 0
    }' "$junit")
  [ -z "$skipped" ] && return 0
  local count
  count=$(printf '%s\n' "$skipped" | wc -l)
  {
    echo "=================================================================================="
    if [ "${MAGCAL_REQUIRE_ALL:-0}" = 1 ]; then
      echo "$who: FAILED: $count test(s) SKIPPED and MAGCAL_REQUIRE_ALL=1 requires every test to run:"
    else
      echo "$who: $count test(s) SKIPPED — they did not run (ctest still counts them as passed;"
      echo "MAGCAL_REQUIRE_ALL=1, as CI sets it, makes this a failure):"
    fi
    printf '%s\n' "$skipped"
    echo "=================================================================================="
  } >&2
  [ "${MAGCAL_REQUIRE_ALL:-0}" = 1 ] && return 1
  return 0
}
