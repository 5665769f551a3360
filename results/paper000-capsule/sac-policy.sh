#!/usr/bin/env bash
# Ships the best capsule policy of the learner comparison (issue 14 items 4-5): SAC after paper
# 000's 36 h guided schedule (wet floors, seed 0), into models/policies/capsule-sac/, and
# evaluates it where item 4 asks: the five training stomachs with Optitrack, train-4 with Hall
# localisation, the 12 unseen stomachs with Hall (as the paper's tests), beside coils off on
# each floor; then the two user-defined paths. tools/capsule_sac_policy.py tabulates and draws the
# evaluations.
#
#   bash results/paper000-capsule/sac-policy.sh [SESSION_DIR] [EPISODES]
#       defaults: runs/014-learners/guided-sac (from `PROTOCOLS=guided bash
#       results/paper000-capsule/learners.sh runs/014-learners 1 sac`), 32 episodes per floor
#
# Rerunning skips the evaluations already written (delete a folder to redo it). About 15 min here.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
SESSION="${1:-runs/014-learners/guided-sac}"
EPISODES="${2:-32}"
DEST=models/policies/capsule-sac
ZERO=runs/paper000-capsule-sac-coils-off
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet
B="$ROOT/target/release/ferrogym"
FINAL="$SESSION/17-stomach-5-extra"
[ -f "$FINAL/policy.json" ] || { echo "no policy in $FINAL: run learners.sh first" >&2; exit 1; }
mkdir -p "$DEST"
cp "$FINAL"/{run.json,policy.json,policy.safetensors,summary.json,episodes.csv,learning_curve.png} "$DEST/"
cp "$SESSION"/{schedule.json,schedule.toml,schedule_reward.png} "$DEST/"
# The run trained on the default floors; name them, so that a later default cannot change them.
.venv/bin/python -c "
import json, sys
r = json.load(open(sys.argv[1]))
r['env_config'].setdefault('tissue_friction', 'wet')
open(sys.argv[1], 'w').write(json.dumps(r, indent=2) + '\n')" "$DEST/run.json"

# eval NAME LOCALISATION STOMACH: the policy into DEST/eval/NAME, coils off into ZERO/NAME.
evaluate() {
  local name=$1 loc=$2 stomach=$3
  [ -f "$DEST/eval/$name/eval.json" ] ||
    "$B" eval "$DEST" --episodes "$EPISODES" --set "localization=$loc" --set "stomach=$stomach" \
      --out "$DEST/eval/$name" | grep "last 100"
  [ -f "$ZERO/$name/eval.json" ] ||
    "$B" eval "$DEST" --policy zero --episodes "$EPISODES" --set "localization=$loc" --set "stomach=$stomach" \
      --out "$ZERO/$name" | grep "last 100"
}
for k in 0 1 2 3 4; do evaluate "train-$k-optitrack" optitrack "train-$k"; done
evaluate train-4-hall hall train-4
for k in $(seq 0 11); do evaluate "test-$k-hall" hall "test-$k"; done
for path in square figure-eight; do
  [ -f "$DEST/track-$path/track.json" ] ||
    "$B" track "$DEST" --path "results/paper000-capsule/paths/$path.txt" --out "$DEST/track-$path" | tail -1
done
# The brief evaluation tests/train.rs repeats (8 episodes on train-4 with Hall).
"$B" eval "$DEST" --episodes 8 --num-envs 8 --set localization=hall --set stomach=train-4 --out "$ZERO/brief" >/dev/null
.venv/bin/python -c "
import json, sys
s = json.load(open(sys.argv[1]))['scenarios'][0]
brief = {k: s[k] for k in ('config', 'summary')} | {'metrics': {k: v for k, v in s['metrics'].items() if k != 'heatmap'}}
brief['command'] = 'ferrogym eval models/policies/capsule-sac --episodes 8 --num-envs 8 --set localization=hall --set stomach=train-4'
open(sys.argv[2], 'w').write(json.dumps(brief, indent=1) + '\n')" "$ZERO/brief/eval.json" "$DEST/eval-brief.json"
.venv/bin/python tools/capsule_sac_policy.py "$DEST" "$ZERO"
.venv/bin/python scripts/shrink_png.py $(find "$DEST" -name '*.png')
echo "shipped in $DEST"
