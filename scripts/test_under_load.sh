#!/usr/bin/env bash
# The README's test command run several times in a row while busy loops load every core: no
# test may depend on a wall-clock window that a busy CPU can miss (issue 34).
#
#   bash scripts/test_under_load.sh [RUNS] [LOADERS]     # default: 3 runs, one loader per core
#
# The loaders are Debian's stress-ng (`--cpu N`, installed here when missing), stopped when the
# script ends however it ends. Each run's log is kept in target/test-under-load/run-K.log; the
# script prints each run's wall time and exit status and fails when any run failed.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
RUNS="${1:-3}"
LOADERS="${2:-$(nproc)}"
if ! command -v stress-ng >/dev/null 2>&1; then
  echo "[load] installing stress-ng" >&2
  apt-get update -qq >/dev/null && apt-get install -y -qq --no-install-recommends stress-ng >/dev/null
fi
LOGS="$ROOT/target/test-under-load"
mkdir -p "$LOGS"
# A time-out as well, so that the loaders end with the runs even if this script is killed hard.
stress-ng --cpu "$LOADERS" --cpu-method loop --quiet --timeout "$((RUNS * 3600))s" &
LOAD=$!
# The loaders are stress-ng's child processes: stop them, then their parent.
stop_load() {
  pkill -TERM -P "$LOAD" 2>/dev/null || true
  kill "$LOAD" 2>/dev/null || true
  wait "$LOAD" 2>/dev/null || true
}
trap stop_load EXIT
failed=0
for k in $(seq 1 "$RUNS"); do
  t0=$(date +%s)
  if bash "$ROOT/scripts/test.sh" >"$LOGS/run-$k.log" 2>&1; then status=passed; else status=FAILED; failed=1; fi
  echo "[load] run $k/$RUNS under $LOADERS busy loops: $status in $(( $(date +%s) - t0 )) s (log: $LOGS/run-$k.log)"
done
exit "$failed"
