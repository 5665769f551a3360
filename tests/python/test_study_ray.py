"""`ferrogym study --ray`: a tiny study's sessions as tasks on a real two-node Ray cluster on
loopback (127.0.0.1 only). Its report equals a `--jobs` run's; a node killed mid-study loses
nothing: its session runs again on the other node from its checkpoint and the study finishes."""
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

from ferrogym import ray_cluster  # noqa: E402
from ferrogym.ray_cluster import LocalRayCluster  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("FERROGYM_BIN", str(ROOT / "target" / "debug" / "ferrogym"))

# 2 cells × 2 sessions of PPO on panda-reach: 2 envs × 16 steps a rollout, a checkpoint every 2.
STUDY = """
env = "panda-reach"
seed = 3
level = 500
[base]
sessions = 2
algo = "ppo"
total_steps = {steps}
env = {{ max_episode_steps = 40, dynamics = "paper" }}
hp = {{ num_envs = 2, n_steps = 16, num_minibatches = 2, update_epochs = 1, checkpoint_every = 2 }}
[[axis]]
name = "gc"
values = [{{ label = "gc", env = {{ gravity_compensation = "zero-gravity" }} }},
          {{ label = "nogc", env = {{ gravity_compensation = "off" }} }}]
"""

# What depends on the machine's speed, not on the sessions' episodes.
TIMING_KEYS = {"wall_s_mean", "steps_per_s_mean", "wall_s"}


def without_timing(report: dict) -> dict:
    """study.json without wall times: the outcomes the sessions' episodes decide."""
    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in TIMING_KEYS and x != "wall_s"}
        if isinstance(v, list):
            return [strip(x) for x in v if not (isinstance(x, dict) and x.get("outcome") == "wall_s")]
        return v
    out = strip(report)
    out.pop("study")
    return out


@pytest.fixture(scope="module")
def cluster():
    c = LocalRayCluster(num_nodes=2, cpus_per_node=1, env={"OMP_NUM_THREADS": "1"})
    c.start()
    sessions = {p.pid for p in c.procs}
    try:
        yield c
    finally:
        c.stop()
    assert not ray_cluster._session_members(sessions), "a Ray process of the cluster outlived stop()"


def study(args, cluster=None, **popen):
    env = {**os.environ, "FERROGYM_PYTHON": str(ROOT / ".venv" / "bin" / "python")}
    if cluster is not None:
        env = {**cluster._env(), **env}
        args = [*args, "--ray", cluster.address]
    return subprocess.Popen([BIN, "study", *args], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **popen)


def finish(p, timeout=900):
    out, _ = p.communicate(timeout=timeout)
    assert p.returncode == 0, out
    return out


def test_a_ray_study_reports_what_a_jobs_study_reports(tmp_path, cluster):
    file = tmp_path / "s.toml"
    file.write_text(STUDY.format(steps=320))
    jobs, on_ray = tmp_path / "jobs", tmp_path / "ray"
    finish(study([str(file), "--out", str(jobs), "--jobs", "2"]))
    out = finish(study([str(file), "--out", str(on_ray)], cluster))
    assert "4 session(s) submitted" in out and out.count("finished ") == 4, out
    a = json.loads((jobs / "study.json").read_text())
    b = json.loads((on_ray / "study.json").read_text())
    assert [c["state"] for c in b["cells"]] == ["done", "done"]
    assert without_timing(a) == without_timing(b)
    # Session by session the same training: the same seeds, episodes and final weights.
    for cell in ("gc", "nogc"):
        for k in range(2):
            x, y = jobs / cell / f"session-{k}", on_ray / cell / f"session-{k}"
            assert json.loads((y / "run.json").read_text())["seed"] == 3 + k
            assert (x / "episodes.csv").read_bytes() == (y / "episodes.csv").read_bytes(), (cell, k)
            assert (x / "policy.safetensors").read_bytes() == (y / "policy.safetensors").read_bytes(), (cell, k)
    # Run again: nothing is left to train.
    again = finish(study([str(file), "--out", str(on_ray)], cluster))
    assert "already done" in again or "every session" in again, again


def trainers_of(pids):
    """{pid: run folder} of the `ferrogym train` processes among `pids`."""
    found = {}
    for pid in pids:
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if len(argv) > 2 and argv[1] == b"train" and b"--out" in argv:
            found[pid] = Path(argv[argv.index(b"--out") + 1].decode())
    return found


def test_a_node_killed_mid_study_costs_a_resume_not_the_study(tmp_path, cluster):
    file = tmp_path / "s.toml"
    file.write_text(STUDY.format(steps=6400))  # 200 rollouts: long enough to be killed mid-way
    out_dir = tmp_path / "out"
    p = study([str(file), "--out", str(out_dir)], cluster)
    # Wait for node 1 (not the head, which runs the driver) to be training a session that has
    # checkpointed, then kill every process of that node: the node is gone.
    node = cluster.procs[1]
    victim = None
    deadline = time.monotonic() + 600
    while victim is None and time.monotonic() < deadline and p.poll() is None:
        for pid, run in trainers_of(ray_cluster._session_members({node.pid})).items():
            if (run / "checkpoint.json").is_file():
                victim = run
                break
        time.sleep(0.2)
    assert victim is not None, "no session on node 1 reached a checkpoint"
    os.killpg(node.pid, signal.SIGKILL)
    for pid in ray_cluster._session_members({node.pid}):
        os.kill(pid, signal.SIGKILL)
    out = finish(p)
    assert "resumed from its checkpoint" in out, out
    log = victim.with_suffix(".log").read_text()
    assert log.count("[ray] node") == 2 and "resuming from its checkpoint" in log, log
    report = json.loads((out_dir / "study.json").read_text())
    assert [c["sessions_finished"] for c in report["cells"]] == [2, 2]
    # The resumed session went on from its checkpoint to its end, each rollout once.
    rows = (victim / "metrics.csv").read_text().strip().splitlines()[1:]
    steps = [int(r.split(",")[1]) for r in rows]
    assert steps == sorted(set(steps)) and steps[-1] == 6400, steps[-5:]
