#!/usr/bin/env bash
# Issue 33 part 2: what the stomachs' relief does to the capsule's axis and motion on
# capsule-track-v1.
#  - contact.md (examples/capsule_contact_check.rs): from 200 poses per training stomach, coils
#    off, how closely the controllers' rest models (the bottom line, `--policy mpc`'s and
#    lp-mpc's default; the swept body) predict one control step's slide on MuJoCo.
#  - axis.md (examples/capsule_floor_axis.rs): for 200 motions per cell drawn as v1 draws them,
#    the orientational error a capsule resting on the floor at the desired position must have
#    (v1's desired axis keeps the tilt its motion started with; the floor's changes), and the
#    torque that holding the capsule off the floor's tilt needs.
#
#   bash results/paper000-capsule/floor-axis.sh       (≈ 1 min)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet --example capsule_contact_check --example capsule_floor_axis
E="$ROOT/target/release/examples"
OUT="results/paper000-capsule/floor-axis"
mkdir -p "$OUT"
{
  echo "# How well the rest models predict one coils-off control step on MuJoCo"
  echo
  echo "\`bash results/paper000-capsule/floor-axis.sh\` (\`cargo run --release --example capsule_contact_check -- 200\`): 200 poses per floor, as an env resets to; the capsule set at rest, coils off, one 0.2 s step. Errors are of the horizontal velocity the step ends at (relative, median; R²) and of the displacement (rms)."
  echo
  "$E/capsule_contact_check" 200
} >"$OUT/contact.md"
{
  echo "# The axis error the floor imposes on a capsule lying on it"
  echo
  echo "\`bash results/paper000-capsule/floor-axis.sh\` (\`cargo run --release --example capsule_floor_axis -- 200\`)."
  echo
  "$E/capsule_floor_axis" 200
} >"$OUT/axis.md"
cat "$OUT/contact.md" "$OUT/axis.md"
