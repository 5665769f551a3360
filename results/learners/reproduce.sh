#!/usr/bin/env bash
# Reproduces results/learners (issue 13): the seven learners on panda-reach Task 1 with
# gravity compensation, ACKTR with paper 002's preset to 5×10⁵ steps, SAC's steps to 3×10⁴.
#
#   bash results/learners/reproduce.sh [RUNS_DIR]      (default runs/learners)
#
# Sequential (one training at a time; the machine has 2 cores): about 2.5 h on this 2-core VM
# without a GPU (the README in this folder has each run's wall time). Finished runs are kept, so
# rerunning continues where it stopped (a run cut mid-way restarts from its checkpoint with
# --resume by hand: `ferrogym train … --out DIR --resume`).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
OUT="${1:-runs/learners}"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1
cargo build --release --quiet
B="$ROOT/target/release/ferrogym"
mkdir -p "$OUT"
run() { # NAME ARGS… : one training unless its folder already holds a finished run
  local name="$1"; shift
  if [ -f "$OUT/$name/policy.json" ]; then echo "[013] $name: finished, kept"; return; fi
  echo "[013] $name"
  "$B" train panda-reach --quiet --target-return 30000 --out "$OUT/$name" "$@" > "$OUT/$name.log" 2>&1
}
N=200000
OFF=(--hp updates_per_step=0.25)   # 2 gradient steps per batch step of 8 envs (see README)
for s in 0 1 2; do run "acktr-gc-s$s" --preset 002-acktr-gc --total-steps 500000 --seed "$s"; done
for s in 0 1 2; do
  run "ppo-gc-s$s" --preset 002-ppo2-gc --total-steps $N --seed "$s"
  run "a2c-s$s" --algo a2c --total-steps $N --seed "$s"
  run "trpo-s$s" --algo trpo --total-steps $N --seed "$s"
  for a in td3 ddpg sac; do run "$a-utd025-s$s" --algo $a --total-steps $N --seed "$s" "${OFF[@]}"; done
done
for s in 0 1 2; do run "sac-s$s" --algo sac --total-steps 40000 --seed "$s"; done
G=() # curve groups: a label given once per run
for s in 0 1 2; do
  G+=("PPO (002-ppo2-gc)=$OUT/ppo-gc-s$s" "A2C=$OUT/a2c-s$s" "ACKTR (002-acktr-gc)=$OUT/acktr-gc-s$s" "TRPO=$OUT/trpo-s$s")
  G+=("DDPG=$OUT/ddpg-utd025-s$s" "TD3=$OUT/td3-utd025-s$s" "SAC=$OUT/sac-utd025-s$s")
done
"$B" curves --steps $N --level 30000 --title "panda-reach Task 1, gravity compensation" --out "$OUT/figure" "${G[@]}"
G=()
for s in 0 1 2; do G+=("SAC (UTD 1)=$OUT/sac-s$s" "PPO (002-ppo2-gc)=$OUT/ppo-gc-s$s"); done
"$B" curves --steps 40000 --level 30000 --title "SAC vs PPO: steps to 3e4" --out "$OUT/sac_vs_ppo" "${G[@]}"
echo "[013] figures in $OUT/figure and $OUT/sac_vs_ppo"
