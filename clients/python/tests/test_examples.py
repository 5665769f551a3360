"""The examples run end to end (tiny budgets)."""
import pathlib
import subprocess
import sys

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def test_random_rollout_example(address):
    out = subprocess.run([sys.executable, str(EXAMPLES / "random_rollout.py"), "--address", address,
                          "--num-envs", "2", "--steps", "60", "--env", "mjcf"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "env steps/s" in out.stdout


def test_sb3_ppo_example_writes_a_learning_curve(address, tmp_path):
    out = subprocess.run([sys.executable, str(EXAMPLES / "sb3_ppo_panda.py"), "--address", address,
                          "--timesteps", "1024", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    png = tmp_path / "learning_curve.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "model.zip").is_file()


def test_rllib_ppo_example_trains_on_a_loopback_cluster(address, tmp_path):
    import pytest

    pytest.importorskip("ray.rllib")
    out = subprocess.run([sys.executable, str(EXAMPLES / "rllib_ppo_panda.py"), "--addresses", address,
                          "--nodes", "1", "--runners", "1", "--envs-per-runner", "2", "--iterations", "2",
                          "--batch", "64", "--max-episode-steps", "10", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "iteration 1: env steps 128" in out.stdout, out.stdout
    rows = (tmp_path / "progress.csv").read_text().splitlines()
    assert rows[0] == "iteration,env_steps,episode_return_mean,episodes" and len(rows) == 3
