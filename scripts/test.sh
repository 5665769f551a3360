#!/usr/bin/env bash
# Every test: sets up what is missing, checks formatting (cargo fmt) and lints (clippy, warnings
# are errors), then runs the Rust tests (unit + integration, real MuJoCo) and the Python tests
# (pytest, against the real binary). Everything runs on the default MuJoCo library (the official
# 2.2.2 build, src/mujoco/library.rs), then a second time on Debian's build.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# The trainer (cargo feature `torch`, on by default) links the venv's PyTorch: torch-sys asks the
# venv's python where libtorch is; build.rs bakes that folder into the binary's rpath.
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1
# libtorch's OpenMP threads busy-wait; unit tests that use libtorch directly (the trainers set their
# own count) run many times faster with one on this 2-core machine.
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
if ! cargo fmt --version >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
  echo "[test] error: cargo fmt and cargo clippy are needed (rustup component add rustfmt clippy)" >&2
  exit 1
fi
cargo fmt --check
cargo clippy --all-targets --quiet -- -D warnings
PYO3_PYTHON="$ROOT/.venv/bin/python" cargo clippy -p ferrogym-native --quiet -- -D warnings
cargo test --all-targets
# The second library: the same test binaries (no rebuild) with Debian's libmujoco first on
# LD_LIBRARY_PATH and FERROGYM_MUJOCO=debian, which the ferrogym processes they start inherit.
echo "[test] the Rust tests again on Debian's MuJoCo 2.2.2 (FERROGYM_MUJOCO=debian)" >&2
CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_RUNNER="$ROOT/scripts/on_library.sh debian" cargo test --all-targets
cargo build --quiet
FERROGYM_BIN="$ROOT/target/debug/ferrogym" .venv/bin/python -m pytest -q -p no:cacheprovider tests/python clients/python/tests
# The first pass sends the remote client's calls over the extension's Rust gRPC client (the
# default where it is built), this one over grpcio: every remote test runs on both transports.
echo "[test] the Python tests again on Debian's MuJoCo 2.2.2 (FERROGYM_MUJOCO=debian), remote calls over grpcio" >&2
FERROGYM_TRANSPORT=grpcio FERROGYM_BIN="$ROOT/target/debug/ferrogym" bash scripts/on_library.sh debian \
  .venv/bin/python -m pytest -q -p no:cacheprovider tests/python clients/python/tests
