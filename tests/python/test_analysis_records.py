"""ferrogym.analysis.records, the Python mirror of src/experiment/records.rs: every record file
kept under results/ and models/ reads, a file the current binary writes reads with its format
version, and a file of another shape is refused naming the field."""
import json
import math
import os
import subprocess
from pathlib import Path

import pytest

from ferrogym.analysis import records

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("FERROGYM_BIN", str(ROOT / "target" / "debug" / "ferrogym"))

READERS = {
    "eval.json": records.load_eval,
    "schedule.json": records.load_schedule,
    "study.json": records.load_study,
    "behaviour.json": records.load_behaviour,
    "curves.json": records.load_groups,
}


def read_any(path: Path):
    if path.name == "sessions.json":
        doc = json.loads(path.read_text())
        return (records.load_groups if isinstance(doc, list) else records.load_schedule_sessions)(path)
    return READERS[path.name](path)


def test_every_kept_record_file_reads():
    names = set(READERS) | {"sessions.json"}
    paths = [p for d in ("results", "models") for p in (ROOT / d).rglob("*.json") if p.name in names]
    seen = {p.name for p in paths}
    assert seen == names, f"a kind of record is no longer kept under results/: {names - seen}"
    for p in paths:
        read_any(p)


def test_a_fresh_eval_reads_with_the_current_format(tmp_path):
    out = subprocess.run(
        [BIN, "eval", "panda-reach", "--episodes", "2", "--num-envs", "2", "--policy", "random",
         "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert out.returncode == 0, out.stderr
    report = records.load_eval(tmp_path / "eval.json")
    assert report.format_version == records.FORMAT_VERSION
    assert report.env == "panda-reach" and report.policy == "random"
    assert report.scenarios[0].summary.episodes == 2
    assert len(report.scenarios[0].episodes) == 2
    assert report.mujoco_library


def test_another_shape_is_refused_naming_the_field(tmp_path):
    p = tmp_path / "sessions.json"
    good = {"format_version": 1, "env": "e", "description": "", "sessions": [],
            "curve": [{"hours": 1.0, "mean": None, "std": 0.5}]}
    p.write_text(json.dumps(good))
    doc = records.load_schedule_sessions(p)
    assert math.isnan(doc.curve[0].mean) and doc.curve[0].std == 0.5
    p.write_text(json.dumps({**good, "curve": [{"hours": 1.0, "mean": 1.0, "std": 0.5, "extra": 2}]}))
    with pytest.raises(records.RecordError, match=r"curve\[0\].*extra"):
        records.load_schedule_sessions(p)
    p.write_text(json.dumps({k: v for k, v in good.items() if k != "env"}))
    with pytest.raises(records.RecordError, match="env is missing"):
        records.load_schedule_sessions(p)


def test_a_fresh_study_report_reads_with_its_statistics(tmp_path):
    import shutil

    out = tmp_path / "fig4-paper"
    shutil.copytree(ROOT / "results" / "paper002-panda" / "fig4-paper", out)
    done = subprocess.run(
        [BIN, "study", "studies/002-fig4-paper.toml", "--out", str(out), "--report-only"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    report = records.load_study(out / "study.json")
    cell = report.cells[0]
    assert cell.statistics.confidence == 0.95
    regret = cell.statistics.cumulative_regret
    assert regret.low <= regret.estimate <= regret.high
    assert math.isclose(regret.estimate, cell.stats.cumulative_regret_mean, rel_tol=1e-12)
    assert len(report.comparisons) == 24
    first = report.comparisons[0]
    assert [o.outcome for o in first.outcomes] == ["cumulative_regret", "steps_to_level", "final_binned_return", "wall_s"]
    assert 0 < first.outcomes[0].p_value <= 1
