#!/usr/bin/env bash
# The main job: sets up what is missing, builds ferrogym in release mode, and runs the gRPC
# server (loopback, port 50051 by default). Extra arguments go to `ferrogym serve`, e.g.
#   bash scripts/run.sh --addr 127.0.0.1:6000 --models-dir my_models
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
cargo build --release --quiet
exec target/release/ferrogym serve "$@"
