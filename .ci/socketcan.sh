#!/usr/bin/env bash
# CI step (called by .ci/run after the host suite): the socketcan tests over a real vcan0,
# on the host where it can have vcan, else in a throwaway QEMU VM (python -m hil.vcan).
# Exit 0 only when the suite passed, or with an explicit "skipped: <reason>" line when vcan0
# cannot be had on this machine. Never passes silently:
#   pytest exit 5 (no tests collected) is a failure: the suite did not run;
#   a missing vcan0 inside the runner is a failure (FS_ECU_VCAN_REQUIRED=1, tests/conftest.py).
# Env: FS_ECU_VCAN_CI_TIMEOUT (s, default 600), FS_ECU_VCAN_STRICT=1 (a skip fails the job).
set -uo pipefail
cd "$(dirname "$0")/.."
reason=$(mktemp); out=$(mktemp); trap 'rm -f "$reason" "$out"' EXIT
strict=(); [ "${FS_ECU_VCAN_STRICT:-0}" = 1 ] && strict=(--strict)
start=$(date +%s)
python -m hil.vcan "${strict[@]}" --timeout "${FS_ECU_VCAN_CI_TIMEOUT:-600}" --skip-reason-file "$reason" -- \
    python -m pytest -q -rs -p no:cacheprovider -m socketcan tests/test_socketcan_*.py 2>&1 | tee "$out"
rc=${PIPESTATUS[0]}
secs=$(( $(date +%s) - start ))
summary=$(grep -E '^(=+ )?[0-9]+ (passed|failed|skipped|error)' "$out" | tail -1)
case $rc in
  0)
    if grep -Eq '[0-9]+ passed' <<<"$summary"; then
      echo "socketcan suite: passed in ${secs} s ($summary)"; exit 0
    fi
    echo "socketcan suite: FAILED: exit 0 but no test passed (${summary:-no pytest summary})"; exit 1;;
  77) echo "socketcan suite: skipped: $(cat "$reason" 2>/dev/null || echo 'see the hil.vcan line above')"; exit 0;;
  5)  echo "socketcan suite: FAILED: pytest collected no socketcan tests (exit 5): nothing ran"; exit 1;;
  124) echo "socketcan suite: FAILED: timed out after ${secs} s"; exit 1;;
  *)  echo "socketcan suite: FAILED (exit $rc) after ${secs} s${summary:+: $summary}"; exit 1;;
esac
