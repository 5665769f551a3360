"""tools/capsule_learners.py keeps every cell it is shown, so that the learner comparison
(paper 000's Figs 6-7) accumulates over machines whose run folders are gone."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "tools" / "capsule_learners.py"


def _cell(runs: Path, name: str, sessions: int, mm: float) -> None:
    """A finished PROTOCOL-LEARNER cell as `train --schedule --sessions K` leaves it (only the
    files capsule_learners.py reads), recorded under a path that no longer exists."""
    cell = runs / name
    summary = {"episodes": 4, "mean_return": -3000.0, "std_return": 1.0, "mean_length": 300.0,
               "final_info_mean": []}
    stage = {"name": "stomach-5-extra", "phase": "stomachs", "dir": "/gone", "hours": 1.0, "end_hours": 36.4,
             "steps": 18000, "episodes": 60, "milestone": True, "level_reached_after_h": None,
             "eval": {"metrics": {"translational_error_mm": mm, "orientational_error_rad": 0.5},
                      "summary": summary}}
    # schedule.json as ferrogym writes it (ferrogym.analysis.records reads it strictly).
    schedule = {"format_version": 1, "env": "capsule-track", "description": "", "hours": 36.4, "level": None,
                "criterion_met_at_h": None, "stages": [stage]}
    dirs = [cell] if sessions == 1 else [cell / f"session-{k}" for k in range(sessions)]
    for d in dirs:
        d.mkdir(parents=True, exist_ok=True)
        (d / "schedule.json").write_text(json.dumps(schedule))
    doc = {"sessions": [{"dir": f"/gone/{name}/{d.name}", "hours": 36.4, "criterion_met_at_h": None} for d in dirs],
           "curve": [{"hours": 0.0, "mean": -14.0, "std": 0.5}, {"hours": 36.4, "mean": -12.0, "std": 0.5}]}
    (cell / "sessions.json").write_text(json.dumps(doc))


def _report(runs: Path, out: Path) -> list:
    subprocess.run([sys.executable, str(SCRIPT), str(runs), str(out)], check=True, capture_output=True)
    assert (out / "learners.png").stat().st_size > 0
    return json.loads((out / "learners.json").read_text())


def test_cells_of_earlier_runs_stay_in_the_report_and_a_rerun_cell_replaces_its_copy(tmp_path):
    out = tmp_path / "report"
    first, second = tmp_path / "machine-1", tmp_path / "machine-2"
    _cell(first, "guided-ppo", 1, 75.0)
    rows = _report(first, out)
    assert [(r["learner"], r["translational_error_mm"]) for r in rows] == [("ppo", 75.0)]

    # A new machine: the first run folder is gone, another learner (two sessions) is trained.
    for f in sorted(first.rglob("*"), reverse=True):
        f.unlink() if f.is_file() else f.rmdir()
    _cell(second, "guided-sac", 2, 60.0)
    rows = _report(second, out)
    assert sorted((r["learner"], r["session"]) for r in rows) == [
        ("ppo", "guided-ppo"), ("sac", "session-0"), ("sac", "session-1")]
    assert (out / "cells" / "guided-sac" / "session-1" / "schedule.json").is_file()

    # PPO trained again, with other figures: its kept copy is replaced, SAC's is kept.
    _cell(second, "guided-ppo", 1, 50.0)
    rows = _report(second, out)
    ppo = [r["translational_error_mm"] for r in rows if r["learner"] == "ppo"]
    assert ppo == [50.0] and sum(r["learner"] == "sac" for r in rows) == 2
