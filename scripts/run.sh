#!/usr/bin/env bash
# The main job: sets up what is missing, builds ferrogym in release mode, and runs it.
# For now the main job lists the registered envs; extra arguments go to `ferrogym envs`.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
cargo build --release --quiet
exec target/release/ferrogym envs "$@"
