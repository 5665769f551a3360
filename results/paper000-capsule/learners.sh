#!/usr/bin/env bash
# Paper 000's learner comparison (Figs 6-7, issue 14 item 5): each learner through the guided
# (schedules/000-guided.toml, 36 h) and the curriculum schedule (000-curriculum.toml, 28.75 h) at
# the same simulated budget, SESSIONS sessions each (the paper used 5), then
# tools/capsule_learners.py draws the reward per step against simulated time per protocol and
# tabulates each session's time to the paper's criterion and its last milestone's errors.
#
#   bash results/paper000-capsule/learners.sh [RUNS_DIR] [SESSIONS] [LEARNER...]
#       defaults: runs/014-learners, 1, ppo a2c acktr trpo ddpg td3 sac
#   EXTRA="--set action_mode=slew" bash results/paper000-capsule/learners.sh ...   (env or trainer flags for every run)
#   PROTOCOLS=guided bash results/paper000-capsule/learners.sh ...   (one protocol only)
#   REPLAY_HP="--hp updates_per_step=1" bash results/paper000-capsule/learners.sh ...   (trainer flags of DDPG, TD3, SAC)
#
# Budget: the on-policy learners run a 36 h schedule (655k steps) in about 20 min here. The
# replay-based ones (DDPG, TD3, SAC) get REPLAY_HP: the on-policy learners' 64 x 64 networks and
# one gradient step per 4 env steps (SB3's default with 8 envs is one per 8), which bring a cell
# to about 30 min. At their defaults (256 x 256, one step per env step) a cell would take about
# 3 h: `ferrogym train capsule-track --algo sac --total-steps 4096 --hp learning_starts=512`
# measured 13.2 s of learning for 3,584 updates at 64 x 64 (3.7 ms each) and 47.6 s at
# 256 x 256 (13.3 ms each).
# Rerunning continues: the finished stages of every session are kept.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
OUT="${1:-runs/014-learners}"
SESSIONS="${2:-1}"
shift 2 || shift $# || true
LEARNERS=("$@")
[ ${#LEARNERS[@]} -gt 0 ] || LEARNERS=(ppo a2c acktr trpo ddpg td3 sac)
read -r -a EXTRA_ARGS <<< "${EXTRA:-}"
read -r -a REPLAY_ARGS <<< "${REPLAY_HP:---hp updates_per_step=0.25 --hp actor_hidden=[64,64]}"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet
B="$ROOT/target/release/ferrogym"
for protocol in ${PROTOCOLS:-guided curriculum}; do
  for algo in "${LEARNERS[@]}"; do
    # The replay learners' critics take actor_hidden's sizes; anneal_lr is the on-policy learners'.
    case "$algo" in ddpg | td3 | sac) hp=("${REPLAY_ARGS[@]}") ;; *) hp=(--hp anneal_lr=false) ;; esac
    "$B" train capsule-track --schedule "schedules/000-$protocol.toml" --algo "$algo" \
      --sessions "$SESSIONS" --seed 0 "${hp[@]}" "${EXTRA_ARGS[@]}" --out "$OUT/$protocol-$algo" --resume --quiet
  done
done
"$ROOT/.venv/bin/python" tools/capsule_learners.py "$OUT" results/paper000-capsule/learners
