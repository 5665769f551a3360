#!/bin/bash
# Fixed-seed training runs of every learner with one binary, for comparing two builds (a
# refactor must leave weights and metrics as they were):
#
#   tools/compare_training.sh BIN OUT          # e.g. the build before, into /tmp/before
#   tools/compare_training.sh BIN2 OUT2        # the build after
#   .venv/bin/python tools/compare_training.py OUT OUT2
#
# Each learner trains panda-reach for 4,096 env steps, 8 envs, seed 7 (DDPG, TD3, SAC with
# learning_starts 1024 and minibatches of 64, so that they update); about a minute on 2 cores.
set -euo pipefail
BIN=$1
OUT=$2
mkdir -p "$OUT"
for algo in ppo a2c acktr trpo sac td3 ddpg; do
  rm -rf "${OUT:?}/$algo"
  extra=()
  case $algo in sac | td3 | ddpg) extra=(--hp learning_starts=1024 --hp batch_size=64) ;; esac
  "$BIN" train panda-reach --algo "$algo" --total-steps 4096 --num-envs 8 --seed 7 --out "$OUT/$algo" --quiet \
    "${extra[@]}" >"$OUT/$algo.log" 2>&1 || { echo "$algo failed: see $OUT/$algo.log" >&2; exit 1; }
  echo "$algo: $OUT/$algo"
done
