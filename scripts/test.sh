#!/usr/bin/env bash
# Every test: sets up what is missing, then runs the Rust tests (unit + integration, real
# MuJoCo) and the Python tests (pytest, against the real binary).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
cargo test --all-targets
cargo build --quiet
FERROGYM_BIN="$ROOT/target/debug/ferrogym" .venv/bin/python -m pytest -q -p no:cacheprovider tests/python clients/python/tests
