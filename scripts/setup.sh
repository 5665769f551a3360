#!/usr/bin/env bash
# Installs everything ferrogym needs on Debian 12 (run as root), idempotently: Debian packages,
# the project virtualenv .venv with pinned Python packages, robosuite's assets. Quick when
# nothing is missing. Used by scripts/run.sh and scripts/test.sh; safe to run by hand.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

log() { echo "[setup] $*" >&2; }

# --- Debian packages ------------------------------------------------------------------------
# g++: torch-sys compiles its C++ wrapper around libtorch (the trainer, cargo feature `torch`).
# libegl1, libgl1, libegl-mesa0, libgl1-mesa-dri: headless rendering (EGL + Mesa; llvmpipe without a GPU).
# chromium: the tests load the live viewer's page in a real headless browser.
APT_PACKAGES=(libmujoco-dev libmujoco-samples libclang-dev protobuf-compiler pkg-config ca-certificates fonts-dejavu-core g++
  libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri chromium)
if ! python3 -c 'import venv, ensurepip' >/dev/null 2>&1; then
  APT_PACKAGES+=(python3 python3-venv python3-pip)
fi
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  log "installing Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# --- Rust toolchain ---------------------------------------------------------------------------
if ! command -v cargo >/dev/null 2>&1; then
  [ -x "$HOME/.cargo/bin/cargo" ] && export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! command -v cargo >/dev/null 2>&1; then
  echo "[setup] error: cargo not found. Install a Rust toolchain (rustup, Rust >= 1.89)." >&2
  exit 1
fi

# --- Python virtualenv --------------------------------------------------------------------------
VENV="$ROOT/.venv"
if [ ! -x "$VENV/bin/python" ]; then
  log "creating virtualenv $VENV"
  python3 -m venv "$VENV"
fi
STAMP="$VENV/.ferrogym-requirements"
WANT="$(cat scripts/requirements.txt; echo robosuite==1.5.2; cat clients/python/pyproject.toml 2>/dev/null || true)"
WANT_HASH="$(printf '%s' "$WANT" | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$STAMP" 2>/dev/null)" != "$WANT_HASH" ]; then
  log "installing pinned Python packages into .venv (log: .venv/pip.log)"
  pip_install() {
    # robosuite is installed without its dependencies on purpose (only its assets are used), so
    # pip's resolver warns about them; keep its output in the log unless the install fails.
    if ! "$VENV/bin/python" -m pip install --disable-pip-version-check "$@" >>"$VENV/pip.log" 2>&1; then
      tail -n 30 "$VENV/pip.log" >&2
      echo "[setup] error: pip install $* failed" >&2
      exit 1
    fi
  }
  pip_install -r scripts/requirements.txt
  pip_install --no-deps robosuite==1.5.2
  if [ -f clients/python/pyproject.toml ]; then
    pip_install --no-deps -e clients/python
  fi
  echo "$WANT_HASH" > "$STAMP"
fi
