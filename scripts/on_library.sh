#!/usr/bin/env bash
# Runs a command on one MuJoCo 2.2.2 library: on_library.sh official|debian|DIR CMD [ARGS...].
# Puts that library's folder first on LD_LIBRARY_PATH (the dynamic loader searches it before a
# binary's RUNPATH) and sets FERROGYM_MUJOCO, which the ferrogym binary and the tests check.
# scripts/test.sh uses it as cargo's test runner, so the same test binaries run again on Debian's
# library without a rebuild (FERROGYM_MUJOCO in cargo's own environment would rerun build.rs).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
choice="$1"; shift
case "$choice" in
  official|debian) dir="$ROOT/.mujoco/$choice" ;;
  *) dir="$choice" ;;
esac
if [ ! -e "$dir/libmujoco.so.2.2.2" ]; then
  echo "[on_library] error: $dir/libmujoco.so.2.2.2 is missing (scripts/setup.sh installs official and debian)" >&2
  exit 2
fi
export FERROGYM_MUJOCO="$choice" LD_LIBRARY_PATH="$dir${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
exec "$@"
