"""tools/capsule_sac_policy.py: the shipped capsule-sac policy's table is what its committed
evaluations say, in the order training stomachs, train-4 with Hall, unseen stomachs by number."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "tools" / "capsule_sac_policy.py"
POLICY = ROOT / "models" / "policies" / "capsule-sac"


def test_the_committed_table_is_drawn_from_the_committed_evaluations(tmp_path):
    policy = tmp_path / "capsule-sac"
    shutil.copytree(POLICY / "eval", policy / "eval")
    # Coils off is not kept (only its figures, in evals.json): a run without it still tables the policy.
    subprocess.run([sys.executable, str(SCRIPT), str(policy), str(tmp_path / "no-coils-off")], check=True,
                   capture_output=True)
    now = json.loads((policy / "evals.json").read_text())["floors"]
    kept = json.loads((POLICY / "evals.json").read_text())["floors"]
    assert [r["floor"] for r in now] == [r["floor"] for r in kept]
    assert [r["floor"] for r in now][:7] == [f"train-{k}-optitrack" for k in range(5)] + ["train-4-hall", "test-0-hall"]
    assert [r["floor"] for r in now][-3:] == ["test-9-hall", "test-10-hall", "test-11-hall"]
    assert [r["policy"] for r in now] == [r["policy"] for r in kept]
    assert all("coils_off" not in r for r in now) and all("coils_off" in r for r in kept)
    # The committed coils-off rows are the baseline the README compares with: the policy turns the
    # axis better on every floor.
    assert all(r["policy"]["orientational_error_rad"] < r["coils_off"]["orientational_error_rad"] - 0.5 for r in kept)
    assert (policy / "evals.png").stat().st_size > 0
