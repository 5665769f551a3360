#!/usr/bin/env bash
# The profile-guided build of results/mujoco-libraries/README.md ("clang 14, thin LTO, PGO"):
# MuJoCo 2.2.2 from Debian's orig tarball built by tools/mujoco_build_from_source.sh with clang 14
# (apt-get install clang-14 lld-14 llvm-14 libclang-rt-14-dev, plus that script's -dev packages),
# thin LTO and -ffp-contract=off (no FMA contraction: its rollouts stay byte-identical to the
# official build's), first instrumented, run on MuJoCo's humanoid and Gymnasium's Humanoid, Ant,
# HalfCheetah and Hopper (`ferrogym check`, 5,000 steps each), then rebuilt with that profile.
# Not part of the product (it does not reach EnvPool on Humanoid either; see the README).
# Usage: bash tools/mujoco_build_pgo.sh SRC_DIR WORK_DIR; the library is WORK_DIR/pgo, run it with
# FERROGYM_MUJOCO=WORK_DIR/pgo. Needs target/release/ferrogym and the project's .venv.
set -euo pipefail
S="$(realpath "$1")"; mkdir -p "$2"; W="$(realpath "$2")"
cd "$(dirname "$0")/.."
BASE="-flto=thin -fuse-ld=lld-14 -ffp-contract=off"
export CC=clang-14 CXX=clang++-14
bash tools/mujoco_build_from_source.sh "$S" "$W/instrumented" "$BASE -fprofile-instr-generate"
rm -rf "$W/profile"; mkdir -p "$W/profile"
A=$(ls -d .venv/lib/python3*/site-packages/gymnasium/envs/mujoco/assets)
for m in /usr/share/mujoco/model/humanoid/humanoid.xml "$A"/{humanoid,ant,half_cheetah,hopper}.xml; do
  LLVM_PROFILE_FILE="$W/profile/%p.profraw" FERROGYM_MUJOCO="$W/instrumented" \
    target/release/ferrogym check "$m" --steps 5000 --this-library-only
done
llvm-profdata-14 merge -o "$W/profile/merged.profdata" "$W"/profile/*.profraw
bash tools/mujoco_build_from_source.sh "$S" "$W/pgo" \
  "$BASE -fprofile-instr-use=$W/profile/merged.profdata -Wno-profile-instr-unprofiled -Wno-profile-instr-out-of-date"
