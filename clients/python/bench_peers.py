"""ferrogym's batch engine beside EnvPool and Gymnasium's AsyncVectorEnv on Gymnasium's own
MuJoCo models (issue 17, item 2): the same MJCF files, envs, threads and physics steps per env
step, random actions, one table with ratios and the raw mj_step limit `ferrogym bench` prints.

    python clients/python/bench_peers.py [--envs 16] [--threads 2] [--steps 32000] [--rounds 3]
    python clients/python/bench_peers.py --install-envpool      # pip install envpool==1.2.5 first

Run it on a quiet machine: every figure is a wall-clock rate (median of --rounds rounds after a
warm-up). What each column runs:
- ferrogym: `ferrogym bench mjcf` on a copy of Gymnasium's XML (its mjcf env: frame_skip as
  Gymnasium's v5 env, reset noise, no reward logic beyond forward velocity), --threads workers;
- EnvPool 1.2.5: `envpool.make_gymnasium(NAME-v4)`, the same XML (EnvPool ships Gymnasium's
  v4 assets) and frame skip, num_threads = --threads, synchronous (batch_size = envs);
- AsyncVectorEnv: `gymnasium.make_vec(NAME-v5, vectorization_mode="async")`, one process per
  env (the machine's cores shared), the mujoco Python package.
The envs differ in their task logic (rewards, termination), not in the physics they step.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import pathlib
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from ferrogym.launch import find_binary

# Gymnasium's model files and the frame skips of its v4/v5 envs (gymnasium/envs/mujoco/*_v5.py).
MODELS = {
    "Ant": ("ant.xml", 5, "torso"),
    "HalfCheetah": ("half_cheetah.xml", 5, "torso"),
    "Hopper": ("hopper.xml", 4, "torso"),
    "Humanoid": ("humanoid.xml", 5, "torso"),
}


def gym_assets() -> pathlib.Path:
    spec = importlib.util.find_spec("gymnasium")
    if spec is None:
        raise SystemExit("gymnasium is not installed")
    return pathlib.Path(spec.submodule_search_locations[0]) / "envs/mujoco/assets"


def ferrogym_rate(models_dir: pathlib.Path, name: str, args) -> dict:
    xml, skip, body = MODELS[name]
    cmd = [find_binary(), "bench", "mjcf", "--models-dir", str(models_dir), "--set", f"model={xml}",
           "--set", f"frame_skip={skip}", "--set", f"forward_body={body}", "--num-envs", str(args.envs),
           "--threads", str(args.threads), "--steps", str(args.steps), "--rounds", str(args.rounds), "--json"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    doc = json.loads(out)
    return {"env_steps_per_s": doc["env_steps_per_s"], "limit_env_steps_per_s":
            doc["limit_physics_steps_per_s"] / doc["physics_steps_per_env_step"], "ratio_to_limit": doc["ratio"]}


def timed(step, actions, n: int, rounds: int) -> float:
    """Median env steps per second of `rounds` rounds of n batch steps (after a warm-up)."""
    for k in range(max(1, n // 10)):
        step(actions[k % len(actions)])
    rates = []
    for _ in range(rounds):
        t = time.perf_counter()
        for k in range(n):
            step(actions[k % len(actions)])
        rates.append(n / (time.perf_counter() - t))
    return statistics.median(rates)


def envpool_rate(name: str, args) -> float | None:
    try:
        import envpool
    except ImportError:
        return None
    env = envpool.make_gymnasium(f"{name}-v4", num_envs=args.envs, num_threads=args.threads, batch_size=args.envs,
                                 seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    shape = (args.envs, *env.action_space.shape)
    actions = [rng.uniform(env.action_space.low, env.action_space.high, shape).astype(np.float32) for _ in range(16)]
    rate = timed(env.step, actions, max(1, args.steps // args.envs), args.rounds) * args.envs
    env.close()
    return rate


def async_rate(name: str, args) -> float:
    import gymnasium as gym

    env = gym.make_vec(f"{name}-v5", num_envs=args.envs, vectorization_mode="async")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    space = env.action_space
    actions = [rng.uniform(space.low, space.high).astype(np.float32) for _ in range(16)]
    # AsyncVectorEnv is slow: a tenth of the steps keeps the run short, the rate is the same.
    rate = timed(env.step, actions, max(1, args.steps // args.envs // 10), args.rounds) * args.envs
    env.close()
    return rate


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=16, help="envs per batch (default 16)")
    p.add_argument("--threads", type=int, default=2, help="simulation threads (default 2)")
    p.add_argument("--steps", type=int, default=32_000, help="env steps per round (default 32000)")
    p.add_argument("--rounds", type=int, default=3, help="timed rounds (default 3; the median is reported)")
    p.add_argument("--models", default=",".join(MODELS), help=f"comma-separated, of {', '.join(MODELS)}")
    p.add_argument("--no-async", action="store_true", help="skip AsyncVectorEnv (the slowest column)")
    p.add_argument("--install-envpool", action="store_true",
                   help="pip install envpool==1.2.5 into this interpreter first (its dependencies: dm-env, "
                        "optree and EnvPool's asset packages; the venv's pinned packages already satisfy the rest)")
    p.add_argument("--json", help="also write every figure to this file")
    args = p.parse_args()
    if args.install_envpool:
        subprocess.run([sys.executable, "-m", "pip", "install", "envpool==1.2.5"], check=True)
    names = [m.strip() for m in args.models.split(",") if m.strip()]
    unknown = [m for m in names if m not in MODELS]
    if unknown:
        raise SystemExit(f"unknown models {unknown}; choose from {', '.join(MODELS)}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        models_dir = pathlib.Path(tmp)
        for name in names:
            shutil.copy(gym_assets() / MODELS[name][0], models_dir)
            row = {"model": name, "ferrogym": ferrogym_rate(models_dir, name, args)}
            row["envpool"] = envpool_rate(name, args)
            row["async_vector_env"] = None if args.no_async else async_rate(name, args)
            rows.append(row)
            print(f"measured {name}", file=sys.stderr, flush=True)
    head = (f"{'model':<12} {'ferrogym':>10} {'EnvPool':>10} {'Async':>10} {'vs EnvPool':>11} {'vs Async':>9}"
            f" {'mj_step limit':>14}")
    print(f"env steps/s, {args.envs} envs, {args.threads} threads (median of {args.rounds} rounds)")
    print(head)
    for r in rows:
        f, e, a = r["ferrogym"]["env_steps_per_s"], r["envpool"], r["async_vector_env"]
        fmt = lambda x: f"{x:>10.0f}" if x else f"{'—':>10}"  # noqa: E731
        ratio = lambda x: f"{f / x:>.2f}×" if x else "—"  # noqa: E731
        print(f"{r['model']:<12} {f:>10.0f} {fmt(e)} {fmt(a)} {ratio(e):>11} {ratio(a):>9}"
              f" {r['ferrogym']['limit_env_steps_per_s']:>14.0f}")
    if any(r["envpool"] is None for r in rows):
        print("EnvPool is not installed: rerun with --install-envpool")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
