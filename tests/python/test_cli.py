"""The ferrogym binary seen from Python, the way users script it: JSON out, exit codes, and the
robosuite Panda figures issue A asks for (memory per mjData under 60 MB)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("FERROGYM_BIN", str(ROOT / "target" / "debug" / "ferrogym"))


def run(*args):
    return subprocess.run([BIN, *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


def robosuite_panda_xml() -> Path:
    import importlib.util

    spec = importlib.util.find_spec("robosuite")
    assert spec is not None, "scripts/setup.sh installs robosuite 1.5.2 into .venv"
    return Path(spec.submodule_search_locations[0]) / "models/assets/robots/panda/robot.xml"


def test_envs_json_lists_mjcf_with_schema():
    out = run("envs", "--json")
    assert out.returncode == 0, out.stderr
    envs = {e["id"]: e for e in json.loads(out.stdout)}
    assert "mjcf" in envs
    schema = {f["name"]: f for f in envs["mjcf"]["config"]}
    assert schema["frame_skip"]["default"] == 5
    assert schema["frame_skip"]["doc"]


def test_check_robosuite_panda_memory_and_speed():
    xml = robosuite_panda_xml()
    assert xml.is_file(), xml
    out = run("check", str(xml), "--steps", "2000", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["counts"]["nu"] == 7
    assert report["reserved_mb_per_data"] < 60.0
    assert report["steps_per_s_per_thread"] > 0


def test_check_unknown_file_exits_nonzero_with_message():
    out = run("check", "does/not/exist.xml")
    assert out.returncode == 1
    assert "does/not/exist.xml" in out.stderr


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))


def test_rollout_npz_reads_with_numpy(tmp_path):
    import numpy as np

    out = tmp_path / "roll.npz"
    res = run("rollout", "panda-reach", "--num-envs", "3", "--steps", "505", "--policy", "random",
              "--seed", "4", "--threads", "2", "--set", "gravity_compensation=false", "--out", str(out))
    assert res.returncode == 0, res.stderr
    d = np.load(out)
    assert d["obs"].shape == (506, 3, 14) and d["obs"].dtype == np.float32
    assert d["actions"].shape == (505, 3, 7)
    assert ((d["obs"] >= 0) & (d["obs"] <= 1)).all(), "paper-scaled observations"
    names = list(d["info_names"])
    assert names == ["reward_tanh", "reward_bonus", "distance_m"]
    terms = d["info"][..., 0] + d["info"][..., 1]
    np.testing.assert_allclose(terms, d["rewards"], rtol=1e-6)
    # 500-step episodes: truncated at step index 499, then the next-step reset row.
    assert d["truncated"][499].all() and not d["truncated"][:499].any()
    assert d["is_first"][500].all() and (d["rewards"][500] == 0).all()
    assert (d["episode_length"][499] == 500).all()
    np.testing.assert_allclose(d["episode_return"][499], d["rewards"][:500].sum(axis=0), rtol=1e-4)


def test_bench_json_reports_the_limit_beside_the_measurement():
    res = run("bench", "mjcf", "--num-envs", "4", "--threads", "2", "--steps", "20", "--rounds", "1", "--json")
    assert res.returncode == 0, res.stderr
    r = json.loads(res.stdout)
    for key in ("env_steps_per_s", "physics_steps_per_s", "limit_physics_steps_per_s", "ratio", "rss_mb"):
        assert r[key] > 0, key
    assert abs(r["ratio"] - r["physics_steps_per_s"] / r["limit_physics_steps_per_s"]) < 0.5
    # The limit on the batch's own trajectory: each worker's time inside MuJoCo is at most its
    # wall time, so the batch cannot beat it.
    assert 0 < r["own_ratio"] <= 1.0 and r["own_limit_physics_steps_per_s"] >= r["physics_steps_per_s"]
    assert abs(r["own_ratio"] - r["physics_steps_per_s"] / r["own_limit_physics_steps_per_s"]) < 1e-9
    assert r["rss_per_env_mb"] >= 0


def test_bench_grpc_measures_step_and_step_stream_against_a_live_server():
    import ferrogym

    with ferrogym.LocalServer(binary=BIN) as server:
        res = run("bench", "mjcf", "--num-envs", "4", "--threads", "1", "--steps", "20", "--rounds", "1", "--json",
                  "--grpc", server.address)
    assert res.returncode == 0, res.stderr
    r = json.loads(res.stdout)
    for key in ("in_process_env_steps_per_s", "grpc_env_steps_per_s", "stream_env_steps_per_s", "round_trip_us",
                "stream_round_trip_us", "in_process_step_us"):
        assert r[key] > 0, key
    # A call over loopback costs more than the step it carries, and the ratios are per round.
    assert r["round_trip_us"] > r["in_process_step_us"] and r["stream_round_trip_us"] > r["in_process_step_us"]
    assert abs(r["stream_ratio"] - r["stream_env_steps_per_s"] / r["in_process_env_steps_per_s"]) < 1e-9
    assert abs(r["grpc_ratio"] - r["grpc_env_steps_per_s"] / r["in_process_env_steps_per_s"]) < 1e-9


def test_rollout_env_config_file_equals_set_flags(tmp_path):
    import numpy as np

    cfg = tmp_path / "env.json"
    cfg.write_text(json.dumps({"gravity_compensation": False, "task": "task3"}))
    common = ("rollout", "panda-reach", "--num-envs", "2", "--steps", "4", "--seed", "1", "--threads", "1")
    a, b = tmp_path / "file.npz", tmp_path / "set.npz"
    res = run(*common, "--env-config", str(cfg), "--out", str(a))
    assert res.returncode == 0, res.stderr
    res = run(*common, "--set", "gravity_compensation=false", "--set", "task=task3", "--out", str(b))
    assert res.returncode == 0, res.stderr
    da, db = np.load(a), np.load(b)
    for key in ("obs", "actions", "rewards"):
        np.testing.assert_array_equal(da[key], db[key])


def test_bad_config_is_a_clear_cli_error():
    res = run("rollout", "panda-reach", "--set", "task=task9", "--steps", "1", "--out", "/tmp/never.npz")
    assert res.returncode == 1
    assert "task1" in res.stderr and "task9" in res.stderr


def test_serve_help_lists_security_flags():
    out = run("serve", "--help")
    assert out.returncode == 0
    for flag in ("--addr", "--models-dir", "--token-file", "--shutdown-grace-s", "--insecure", "--tls-cert",
                 "--idle-timeout-s"):
        assert flag in out.stdout, flag
