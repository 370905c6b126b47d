#!/usr/bin/env bash
# Runs lint, the unit tests (no roscore) and every rostest; run inside ./env.sh.
# Prints one closing line "tests: N passed, N failed" and exits non-zero on any failure.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
unit_only=0
[ "${1:-}" = "--unit-only" ] && unit_only=1
passed=0; failed=0; failures=()

echo "== ruff"
if ruff check src scripts test tools; then passed=$((passed+1)); else failed=$((failed+1)); failures+=("ruff"); fi

echo "== unit tests (pytest test/unit)"
python -m pytest -q -p no:cacheprovider test/unit
rc=$?
if [ $rc -eq 0 ]; then passed=$((passed+1))
elif [ $rc -eq 5 ]; then echo "pytest collected no tests: that is a failure"; failed=$((failed+1)); failures+=("pytest: no tests")
else failed=$((failed+1)); failures+=("pytest test/unit"); fi

if [ $unit_only = 0 ]; then
  shopt -s nullglob
  tests=(test/rostest/*.test)
  if [ ${#tests[@]} -eq 0 ]; then echo "no rostest files found: that is a failure"; failed=$((failed+1)); failures+=("rostest: none"); fi
  for t in "${tests[@]}"; do
    echo "== rostest $t"
    if timeout 300 rostest --text franka_robot_controller_pi "$(basename "$t")"; then
      passed=$((passed+1))
    else
      failed=$((failed+1)); failures+=("rostest $(basename "$t")")
    fi
  done
fi

echo
for f in "${failures[@]}"; do echo "FAILED: $f"; done
echo "tests: $passed passed, $failed failed"
[ $failed -eq 0 ]
