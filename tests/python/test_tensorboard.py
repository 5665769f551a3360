"""A training run's TensorBoard event file, read by TensorBoard's own reader (EventAccumulator):
the same scalars as metrics.csv, by global step, before and after a resume."""
import csv
import math
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("FERROGYM_BIN", str(ROOT / "target" / "debug" / "ferrogym"))
TINY = ["--num-envs", "4", "--hp", "n_steps=8", "--set", "max_episode_steps=20", "--quiet"]


def train(*args):
    out = subprocess.run([BIN, "train", "panda-reach", *args, *TINY], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr


def event_files(run: Path):
    return sorted(run.glob("events.out.tfevents.*"))


def tensorboard_scalars(run: Path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run), size_guidance={"scalars": 0})  # 0: keep every event
    acc.Reload()
    assert acc.file_version == 2.0, "the first event says brain.Event:2"
    return {tag: acc.Scalars(tag) for tag in acc.Tags()["scalars"]}


def csv_tolerance(text: str) -> float:
    """Half a unit of the CSV's last decimal (0 for integers and scientific notation)."""
    if "." in text and "e" not in text.lower():
        return 0.5 * 10.0 ** -len(text.split(".")[1])
    return 0.0


def assert_event_file_equals_metrics_csv(run: Path, rollouts: int):
    with open(run / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == rollouts
    columns = [c for c in rows[0] if c != "global_step"]
    # The common columns are tagged train/<column>; the learner's own carry their names (losses/…).
    tag = {c: c if "/" in c else f"train/{c}" for c in columns}
    assert "losses/approx_kl" in tag and "train/time_s" in tag.values()
    scalars = tensorboard_scalars(run)
    assert sorted(scalars) == sorted(tag.values())
    steps = [int(r["global_step"]) for r in rows]
    assert steps == [32 * (i + 1) for i in range(rollouts)], "4 envs × 8 steps per rollout"
    for c in columns:
        events = scalars[tag[c]]
        assert [e.step for e in events] == steps, c
        for e, r in zip(events, rows):
            want = float(r[c])
            assert e.wall_time > 1.7e9
            if math.isnan(want):
                assert math.isnan(e.value), (c, e.step)
            else:
                # float32 in the event, rounded decimals in the CSV.
                assert abs(e.value - want) <= csv_tolerance(r[c]) + 1e-6 * abs(want), (c, e.step, e.value, r[c])


def test_the_event_file_holds_metrics_csv_and_a_resume_continues_it(tmp_path):
    run = tmp_path / "run"
    train("--total-steps", "192", "--hp", "checkpoint_every=3", "--out", str(run))
    files = event_files(run)
    assert len(files) == 1 and files[0].name.endswith(".ferrogym"), files
    assert_event_file_equals_metrics_csv(run, 6)
    assert any(e.value > 0 for e in tensorboard_scalars(run)["train/episodes"]), "20-step episodes ended"

    # The checkpoint after rollout 6, kept aside; two more rollouts, then the folder as a crash
    # after rollout 8 but before its checkpoint leaves it: rows and events past the checkpoint.
    checkpoint = (run / "checkpoint.json").read_text()
    weights = (run / "weights-000006.safetensors").read_bytes()
    train("--total-steps", "256", "--resume", "--out", str(run))
    assert_event_file_equals_metrics_csv(run, 8)
    (run / "checkpoint.json").write_text(checkpoint)
    (run / "weights-000006.safetensors").write_bytes(weights)

    # The resume drops rollouts 7 and 8 from metrics.csv and the event file, then continues both.
    train("--total-steps", "384", "--resume", "--out", str(run))
    assert event_files(run) == files, "one event file per run"
    assert_event_file_equals_metrics_csv(run, 12)
