#!/usr/bin/env bash
# The main job: sets up what is missing, builds ferrogym in release mode, and runs the gRPC
# server (loopback, port 50051 by default). Extra arguments go to `ferrogym serve`, e.g.
#   bash scripts/run.sh --addr 127.0.0.1:6000 --models-dir my_models
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# The trainer (cargo feature `torch`, on by default) links the venv's PyTorch: torch-sys asks the
# venv's python where libtorch is; build.rs bakes that folder into the binary's rpath.
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1
cargo build --release --quiet
exec target/release/ferrogym serve "$@"
