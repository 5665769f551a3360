# Sourced by keep.sh and variants.sh.
#
# keep_schedule SRC DEST: copies what results/paper000-capsule keeps of one schedule run: its
# schedule.json and schedule_reward.png, and every milestone's eval.json and heatmap into
# DEST/milestones/STAGE/.
keep_schedule() {
  local src="$1" dest="$2" e stage
  mkdir -p "$dest"
  cp "$src/schedule.json" "$src/schedule_reward.png" "$dest/"
  for e in "$src"/*/eval; do
    stage="$(basename "$(dirname "$e")")"
    mkdir -p "$dest/milestones/$stage"
    cp "$e/eval.json" "$e/reward_heatmap_baseline.png" "$dest/milestones/$stage/"
  done
}
