#!/usr/bin/env bash
# Issue 19 item 1: why ferrogym's servicer agent learns ~18× faster than the thesis' (paper 001).
#
#   bash results/paper001-servicer/reproduce.sh            # ~70 min on a 2-core machine
#
# Trains servicer-sync with ferrogym's default PPO ("ours", two seeds) and with the thesis'
# networks and learning rate (presets/001-thesis.toml), each for 600k agent steps (~430
# episodes of 420 s), then one ablation per modelling choice the thesis leaves open, each from
# ours with one thing changed (the 0.1 s agent step gets 1.2M steps: ~290 episodes); evaluates every final policy on 64
# episodes of the baseline and of the scenario that sets ours apart from the thesis (joint-state
# against end-effector noise), and draws the learning curves against episodes. Runs that finished are
# kept (re-running resumes), so the script can be stopped and started again.
# Outputs: $RUNS/<name>/ (runs and evals), results/paper001-servicer/{curves-*,ablations.json}.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
RUNS=${RUNS:-runs/paper001-servicer}
BIN=${FERROGYM_BIN:-target/release/ferrogym}
OUT=results/paper001-servicer
mkdir -p "$RUNS" "$OUT"

# name | total steps | extra train arguments
RUNS_TABLE=(
  "ours-s0|600000|--seed 0"
  "ours-s1|600000|--seed 1"
  "lr1e-5|600000|--seed 0 --hp learning_rate=1e-5"
  "net3x300|600000|--seed 0 --hp actor_hidden=[300,300,300] --hp critic_hidden=[300,300,300]"
  "rate0.05|600000|--seed 0 --set max_joint_rate_rad_s=0.05"
  "rate0.2|600000|--seed 0 --set max_joint_rate_rad_s=0.2"
  "step0.1|1200000|--seed 0 --set agent_step_s=0.1"
  "no-time-term|600000|--seed 0 --set time_penalty=0"
  "no-normalisation|600000|--seed 0 --hp norm_obs=false --hp norm_reward=false"
  "thesis-s0|600000|--seed 0 --preset 001-thesis"
  "no-collision-term|600000|--seed 0 --set collision_penalty=0 --set terminate_on_collision=false"
)
# SKIP="name …": runs not trained now (e.g. the long thesis run, to come back to).
SKIP=${SKIP:-}

SCENARIOS=(--scenario baseline --scenario joint-noise-mid --scenario ee-noise-mid)

for row in "${RUNS_TABLE[@]}"; do
  IFS='|' read -r name steps extra <<<"$row"
  dir="$RUNS/$name"
  if [[ " $SKIP " == *" $name "* ]]; then
    echo "== skip $name"
    continue
  fi
  if [[ ! -f "$dir/summary.json" ]]; then
    echo "== train $name ($steps steps)"
    resume=()
    [[ -f "$dir/run.json" ]] && resume=(--resume)
    # shellcheck disable=SC2086 # $extra is a list of arguments
    "$BIN" train servicer-sync --num-envs 16 --total-steps "$steps" $extra --out "$dir" "${resume[@]}" --quiet
  fi
  if [[ ! -f "$dir/eval-scenarios/eval.json" ]]; then
    echo "== eval $name"
    "$BIN" eval "$dir" --episodes 64 "${SCENARIOS[@]}" --out "$dir/eval-scenarios" >/dev/null
  fi
done

[[ -n $SKIP ]] && { echo "some runs skipped: no figures or table"; exit 0; }

# Learning curves against episodes: ours against the thesis' setup, then every ablation.
"$BIN" curves "ours=$RUNS/ours-s0" "ours=$RUNS/ours-s1" "thesis (001-thesis preset)=$RUNS/thesis-s0" \
  --x episodes --level=-20 --title "servicer-sync: ferrogym's PPO against the thesis' networks and learning rate" \
  --out "$OUT/curves-thesis" >/dev/null
groups=()
for row in "${RUNS_TABLE[@]}"; do
  IFS='|' read -r name _ _ <<<"$row"
  [[ $name == ours-s1 || $name == thesis-s0 ]] && continue
  groups+=("$name=$RUNS/$name")
done
"$BIN" curves "${groups[@]}" --x episodes --steps 430 --level=-20 \
  --title "servicer-sync: one modelling choice changed at a time (first 430 episodes)" \
  --out "$OUT/curves-ablations" >/dev/null

# One table: success at the four tolerances, the tightest tolerance held, the scenarios at
# {5 cm, 5 deg}, training time.
python3 - "$RUNS" "$OUT/ablations.json" "${RUNS_TABLE[@]}" <<'PY'
import json, sys
runs, out, rows = sys.argv[1], sys.argv[2], sys.argv[3:]
table = []
for row in rows:
    name, steps, extra = row.split("|")
    summary = json.load(open(f"{runs}/{name}/summary.json"))
    ev = json.load(open(f"{runs}/{name}/eval-scenarios/eval.json"))
    by = {sc["scenario"]: sc["metrics"] for sc in ev["scenarios"]}
    m = by["baseline"]
    table.append({
        "name": name, "args": extra, "steps": summary["global_step"], "episodes": summary["episodes"],
        "wall_s": round(summary["wall_s"], 1), "steps_per_s": round(summary["steps_per_s"]),
        "final_mean_return": round(summary["final_mean_return"], 2),
        "eval_episodes": len(m["longest_stretch_s"]),
        "success_rate": m["success_rate"], "tightest_tolerance_cm_deg": m.get("tightest_tolerance_cm_deg"),
        "scenario_success_5cm_5deg": {k: v["success_rate"][0] for k, v in by.items()},
    })
json.dump(table, open(out, "w"), indent=2)
extra = ["joint-noise-mid", "ee-noise-mid"]
print("| run | changed | episodes | wall s | {5 cm, 5°} | {4 cm, 4°} | {3.5 cm, 3.5°} | {5 cm, 10°} | tightest ≥ 95 % (cm = deg) | "
      + " | ".join(extra) + " |")
print("|---|---|---|---|---|---|---|---|---|" + "---|" * len(extra))
for t in table:
    r = " | ".join(f"{100 * x:.0f} %" for x in t["success_rate"])
    e = " | ".join(f"{100 * t['scenario_success_5cm_5deg'][k]:.0f} %" if k in t["scenario_success_5cm_5deg"] else "–"
                   for k in extra)
    print(f"| {t['name']} | `{t['args']}` | {t['episodes']} | {t['wall_s']} | {r} | {t['tightest_tolerance_cm_deg']} | {e} |")
PY

# The figures are committed: palette-encode them (~15× smaller, same look).
.venv/bin/python scripts/shrink_png.py "$OUT"
