#!/usr/bin/env bash
# Runs lint, the unit tests (no roscore) and every rostest; run inside ./env.sh.
# Counts individual tests across pytest and rostest and ends with one line
# "tests: N passed, N failed"; exits non-zero on any failure (including no tests found).
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
unit_only=0
[ "${1:-}" = "--unit-only" ] && unit_only=1
passed=0; failed=0; failures=(); details=()
logdir="$(mktemp -d)"
trap 'rm -rf "$logdir"' EXIT

echo "== ruff"
if ruff check src scripts test tools; then passed=$((passed+1)); else failed=$((failed+1)); failures+=("ruff"); fi

echo "== unit tests (pytest test/unit)"
python -m pytest -q -p no:cacheprovider test/unit 2>&1 | tee "$logdir/pytest.log"
rc=${PIPESTATUS[0]}
summary="$(grep -E '^[=]* ?[0-9]+ (passed|failed)|^[0-9]+ (passed|failed|error)' "$logdir/pytest.log" | tail -1)"
np=$(grep -oE '[0-9]+ passed' <<<"$summary" | grep -oE '[0-9]+' || echo 0)
nf=$(( $(grep -oE '[0-9]+ failed' <<<"$summary" | grep -oE '[0-9]+' || echo 0) + $(grep -oE '[0-9]+ error' <<<"$summary" | grep -oE '[0-9]+' || echo 0) ))
passed=$((passed+np)); failed=$((failed+nf))
if [ $rc -eq 5 ]; then echo "pytest collected no tests: that is a failure"; failed=$((failed+1)); failures+=("pytest: no tests")
elif [ $rc -ne 0 ]; then failures+=("pytest test/unit (exit $rc)"); [ "$nf" -eq 0 ] && failed=$((failed+1)); fi
# pytest's short summary ("FAILED test/...::name - message"), repeated at the end
while IFS= read -r line; do details+=("${line:0:400}"); done < <(grep -E '^(FAILED|ERROR) ' "$logdir/pytest.log")

if [ $unit_only = 0 ]; then
  shopt -s nullglob
  tests=(test/rostest/*.test)
  if [ ${#tests[@]} -eq 0 ]; then echo "no rostest files found: that is a failure"; failed=$((failed+1)); failures+=("rostest: none"); fi
  for t in "${tests[@]}"; do
    name="$(basename "$t")"
    echo "== rostest $name"
    timeout 600 rostest franka_robot_controller_pi "$name" > "$logdir/$name.raw" 2>&1
    rc=$?
    # rostest colours its non-zero counts (ESC[1;31m * ERRORS: 1ESC[0m): without the colours
    sed 's/\x1b\[[0-9;]*m//g' "$logdir/$name.raw" > "$logdir/$name.log"
    grep -v "File system loop" "$logdir/$name.log" | sed -n '/^\[ROSTEST\]-----/,$p'
    n=$(grep -oE '^ \* TESTS: [0-9]+' "$logdir/$name.log" | grep -oE '[0-9]+' || echo 0)
    e=$(grep -oE '^ \* ERRORS: [0-9]+' "$logdir/$name.log" | grep -oE '[0-9]+' || echo 0)
    f=$(grep -oE '^ \* FAILURES: [0-9]+' "$logdir/$name.log" | grep -oE '[0-9]+' || echo 0)
    # each failed test case and the line after it (the assertion's message), repeated at the end
    while IFS= read -r line; do details+=("$name: ${line:0:400}"); done < <(
      grep -A1 -E '^\[[^]]+\]\[(FAILURE|ERROR)\]' "$logdir/$name.log" | grep -v '^--$')
    bad=$((e+f))
    passed=$((passed+n-bad)); failed=$((failed+bad))
    if [ $rc -ne 0 ] || [ "$n" -eq 0 ]; then
      failures+=("rostest $name (exit $rc)")
      [ $bad -eq 0 ] && failed=$((failed+1))
      echo "--- last lines of the rostest output:"; grep -v "File system loop" "$logdir/$name.log" | tail -40
    fi
  done
fi

echo
for d in "${details[@]}"; do echo "  $d"; done
for f in "${failures[@]}"; do echo "FAILED: $f"; done
echo "tests: $passed passed, $failed failed"
[ $failed -eq 0 ] && [ ${#failures[@]} -eq 0 ]
