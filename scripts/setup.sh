#!/usr/bin/env bash
# Installs everything ferrogym needs on Debian 12 (run as root), idempotently: Debian packages,
# the project virtualenv .venv with pinned Python packages, robosuite's assets, and the MuJoCo
# 2.2.2 library choices in .mujoco/ (the official build from PyPI's wheel, a link to Debian's). Quick when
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

# --- MuJoCo 2.2.2 libraries (src/mujoco/library.rs) ------------------------------------------
# .mujoco/official: the official MuJoCo 2.2.2 build (compiled with AVX), the very file that PyPI's
# mujoco==2.2.2 wheel ships as mujoco/libmujoco.so.2.2.2 (same version, ABI and SONAME as Debian's;
# needs only glibc). The wheel and the file are checked by SHA-256. .mujoco/debian: a link to
# Debian's libmujoco 2.2.2 (no AVX), so FERROGYM_MUJOCO=debian can put it first on LD_LIBRARY_PATH.
MJ_DIR="$ROOT/.mujoco"
MJ_LIB=libmujoco.so.2.2.2
MJ_OFFICIAL_SHA256=63bb16223b4ef9b86485aea53a9c83d61506ed3131dfd4b62c001f24809d4d61
MJ_WHEEL=mujoco-2.2.2-cp310-cp310-manylinux_2_17_x86_64.manylinux2014_x86_64.whl
MJ_WHEEL_SHA256=a074ea3d63ecc504367df46aa73b3066cd9e7d7ebfe8a48261fba04a9ca232ea
mkdir -p "$MJ_DIR/debian"
ln -sfn "/usr/lib/$(uname -m)-linux-gnu/$MJ_LIB" "$MJ_DIR/debian/$MJ_LIB"
have_sha() { [ "$(sha256sum "$1" 2>/dev/null | cut -d' ' -f1)" = "$2" ]; }
if [ "$(uname -m)" = x86_64 ] && ! have_sha "$MJ_DIR/official/$MJ_LIB" "$MJ_OFFICIAL_SHA256"; then
  log "installing the official MuJoCo 2.2.2 build (PyPI's mujoco==2.2.2 wheel) into .mujoco/official"
  mkdir -p "$MJ_DIR/cache" "$MJ_DIR/official"
  if ! have_sha "$MJ_DIR/cache/$MJ_WHEEL" "$MJ_WHEEL_SHA256"; then
    # Python 3.10's wheel: the library inside is the same in every CPython wheel of 2.2.2, and
    # only the library is used (nothing is installed into a Python).
    "$VENV/bin/python" -m pip download --disable-pip-version-check --quiet --no-deps --only-binary=:all: \
      --python-version 3.10 --platform manylinux2014_x86_64 mujoco==2.2.2 -d "$MJ_DIR/cache" >&2
  fi
  if ! have_sha "$MJ_DIR/cache/$MJ_WHEEL" "$MJ_WHEEL_SHA256"; then
    echo "[setup] error: $MJ_DIR/cache/$MJ_WHEEL is missing or its SHA-256 is not $MJ_WHEEL_SHA256" >&2
    exit 1
  fi
  "$VENV/bin/python" - "$MJ_DIR/cache/$MJ_WHEEL" "$MJ_DIR/official/$MJ_LIB.part" <<'PY'
import shutil, sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as wheel, wheel.open("mujoco/libmujoco.so.2.2.2") as src, open(sys.argv[2], "wb") as dst:
    shutil.copyfileobj(src, dst)
PY
  if ! have_sha "$MJ_DIR/official/$MJ_LIB.part" "$MJ_OFFICIAL_SHA256"; then
    echo "[setup] error: the wheel's $MJ_LIB does not have SHA-256 $MJ_OFFICIAL_SHA256" >&2
    exit 1
  fi
  chmod 755 "$MJ_DIR/official/$MJ_LIB.part"
  mv -f "$MJ_DIR/official/$MJ_LIB.part" "$MJ_DIR/official/$MJ_LIB"
fi

# --- The in-process engine for Python (clients/python/native → ferrogym._native) --------------
# Built in the release profile, as the server is (users step their envs with it, and its remote
# transport is the Rust gRPC client: a dev build would cost them speed), and linked into the
# package folder, where the editable install of clients/python finds it. Cargo's own up-to-date
# check keeps this to a second when nothing changed. Without it the Python client still works
# over gRPC (ferrogym.local.available() is then False, and grpcio carries the calls).
if [ "${FERROGYM_SKIP_NATIVE:-0}" != 1 ]; then
  TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
  if [ ! -e "$TARGET/release/lib_native.so" ]; then
    log "building ferrogym's Python extension (clients/python/native; first time: a few minutes)"
  fi
  PYO3_PYTHON="$VENV/bin/python" cargo build --quiet --release -p ferrogym-native
  ln -sfn "$TARGET/release/lib_native.so" "$ROOT/clients/python/ferrogym/_native.abi3.so"
fi
