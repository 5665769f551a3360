#!/usr/bin/env bash
# The experiment behind results/mujoco-libraries/README.md's "A third library, built here": MuJoCo
# 2.2.2 compiled from Debian's orig tarball (mujoco_2.2.2.orig.tar.gz, SHA-256
# 7aad590d2ec6056f0235021e493db014784452538e45513c4c022de22d8270b0, from
# deb.debian.org/debian/pool/main/m/mujoco/) with gcc 12, third-party libraries from Debian's -dev
# packages (apt-get install libccd-dev libqhull-dev libtinyxml2-dev liblodepng-dev
# libtinyobjloader-dev), -O3 -march=x86-64-v3 (AVX2, FMA). Not part of the product: it lost to the
# official build. Usage: bash tools/mujoco_build_from_source.sh SRC_DIR OUT_DIR [EXTRA_FLAGS]; then
# FERROGYM_MUJOCO=OUT_DIR ferrogym check ... runs on it (reported as custom). CC and CXX pick the
# compilers (default gcc, g++; e.g. CC=clang-14 CXX=clang++-14).
set -euo pipefail
CC="${CC:-gcc}"; CXX="${CXX:-g++}"
S="$(realpath "$1")"; mkdir -p "$2"; B="$(realpath "$2")"; EXTRA="${3:-}"
FLAGS="$EXTRA -O3 -march=x86-64-v3 -fPIC -fvisibility=hidden -DMUJOCO_DLL_EXPORTS -D_GNU_SOURCE -DCCD_STATIC_DEFINE -DmjUSEPLATFORMSIMD -I$S/include -I$S/src -I/usr/include/libqhull_r"
cd $S
find src/engine src/user src/xml src/render src/ui -name "*.c" -o -name "*.cc" | sort > $B/files.txt
compile() {
  f="$1"; o="$B/$(echo "$f" | tr / _).o"
  case "$f" in
    *.c) $CC -std=c11 $FLAGS -c "$f" -o "$o" ;;
    *.cc) $CXX -std=c++17 $FLAGS -c "$f" -o "$o" ;;
  esac
}
export -f compile; export FLAGS B S CC CXX
xargs -P 2 -I{} bash -c 'compile {}' < $B/files.txt
$CXX $EXTRA -shared -o $B/libmujoco.so.2.2.2 -Wl,-soname,libmujoco.so.2.2.2 $B/*.o -lccd -lqhull_r -ltinyxml2 -llodepng -ltinyobjloader -lpthread -lm -ldl
echo built $B/libmujoco.so.2.2.2
