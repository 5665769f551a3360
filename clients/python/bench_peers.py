"""ferrogym's batch engine beside EnvPool and Gymnasium's AsyncVectorEnv on Gymnasium's own
MuJoCo models: the same MJCF files, envs, threads and physics steps per env step, random
actions, one table with ratios and the raw mj_step limits `ferrogym bench` prints.

    python clients/python/bench_peers.py [--envs 16] [--threads 2] [--steps 32000] [--rounds 5]
    python clients/python/bench_peers.py --install-envpool      # pip install envpool==1.2.5 first

Run it on a quiet machine: every figure is a wall-clock rate, the median of --rounds rounds.
The rounds are interleaved (one round of each ferrogym library, then one of EnvPool, then the
next round), so a machine whose speed drifts slows every column alike. What each column runs:
- ferrogym: `ferrogym bench mjcf` on a copy of Gymnasium's XML (its mjcf env: frame_skip as
  Gymnasium's v5 env, reset noise, no reward logic beyond forward velocity), --threads workers,
  once per MuJoCo 2.2.2 library in --libraries (FERROGYM_MUJOCO: `official` is the default
  build, with AVX; `debian` is Debian's), each beside raw mj_step on its own library;
- EnvPool 1.2.5: `envpool.make_gymnasium(NAME-v4)`, the same XML (EnvPool ships Gymnasium's
  v4 assets) and frame skip, num_threads = --threads, synchronous (batch_size = envs);
- AsyncVectorEnv: `gymnasium.make_vec(NAME-v5, vectorization_mode="async")`, one process per
  env (the machine's cores shared), the mujoco Python package;
- in Python: the same mjcf env through `ferrogym.make_vec` (the extension's engine in this
  process), where the extension is built; ratios to the first library's `ferrogym bench` and to
  EnvPool, per round.
The envs differ in their task logic (rewards, termination), not in the physics they step.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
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


def ferrogym_round(models_dir: pathlib.Path, name: str, library: str, args) -> dict:
    """One round of `ferrogym bench` on `library`: the batch and raw mj_step on that library."""
    xml, skip, body = MODELS[name]
    cmd = [find_binary(), "bench", "mjcf", "--models-dir", str(models_dir), "--set", f"model={xml}",
           "--set", f"frame_skip={skip}", "--set", f"forward_body={body}", "--num-envs", str(args.envs),
           "--threads", str(args.threads), "--steps", str(max(1, args.steps // args.envs)), "--rounds", "1",
           "--this-library-only", "--json"]
    env = dict(os.environ, FERROGYM_MUJOCO=library)
    doc = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout)
    expected = library if library in ("official", "debian") else "custom"  # a folder is a custom build
    if doc["mujoco_library"] != expected:
        raise SystemExit(f"asked ferrogym for the {library} library, it ran on {doc['mujoco_library']}")
    return {"env_steps_per_s": doc["env_steps_per_s"],
            "limit_env_steps_per_s": doc["limit_physics_steps_per_s"] / doc["physics_steps_per_env_step"],
            "ratio_to_limit": doc["ratio"]}


def fresh_actions(space, rows: tuple, n: int) -> np.ndarray:
    """n batches of uniform random actions, a fresh one per step as `ferrogym bench` draws them
    (the cost of a step depends on the state the actions lead to: contacts, falls)."""
    rng = np.random.default_rng(0)
    return rng.uniform(space.low, space.high, (n, *rows, *space.shape)).astype(np.float32)


def timed(step, actions, n: int) -> float:
    """Env steps (rows) per second of n batch steps."""
    t = time.perf_counter()
    for k in range(n):
        step(actions[k % len(actions)])
    return n / (time.perf_counter() - t)


class BatchColumn:
    """A vector env kept between rounds: each round steps it `--steps` env steps on fresh
    random actions (drawn once, the same every round) and reports env steps/s."""

    def __init__(self, env, single_action_space, args):
        self.env = env
        self.env.reset()
        self.n, self.envs = max(1, args.steps // args.envs), args.envs
        self.actions = fresh_actions(single_action_space, (args.envs,), self.n)
        timed(self.env.step, self.actions, max(1, self.n // 10))  # warm-up

    def round(self) -> float:
        return timed(self.env.step, self.actions, self.n) * self.envs

    def close(self) -> None:
        self.env.close()


def envpool_column(name: str, args) -> BatchColumn:
    """EnvPool 1.2.5's synchronous batch of the same model."""
    import envpool

    env = envpool.make_gymnasium(f"{name}-v4", num_envs=args.envs, num_threads=args.threads,
                                 batch_size=args.envs, seed=0)
    return BatchColumn(env, env.action_space, args)


def in_python_column(models_dir: pathlib.Path, name: str, args) -> BatchColumn:
    """ferrogym's engine inside this Python process (`ferrogym.make_vec`, the extension), the same
    mjcf env as the `ferrogym bench` column. It runs on the library the extension loads (the
    official build unless LD_LIBRARY_PATH says otherwise)."""
    import ferrogym

    xml, skip, body = MODELS[name]
    env = ferrogym.make_vec("mjcf", num_envs=args.envs, num_threads=args.threads, seed=0,
                            models_dir=str(models_dir), model=xml, frame_skip=skip, forward_body=body)
    return BatchColumn(env, env.single_action_space, args)


def have_in_python() -> bool:
    try:
        import ferrogym.local

        return ferrogym.local.available()
    except ImportError:
        return False


def have_envpool() -> bool:
    return importlib.util.find_spec("envpool") is not None


def median_row(rounds: list[dict]) -> dict:
    """Per-key medians of ferrogym's rounds (the ratio too: the median of the per-round ratios)."""
    return {k: statistics.median(r[k] for r in rounds) for k in rounds[0]}


def async_rate(name: str, args) -> float:
    import gymnasium as gym

    env = gym.make_vec(f"{name}-v5", num_envs=args.envs, vectorization_mode="async")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    space = env.action_space
    actions = [rng.uniform(space.low, space.high).astype(np.float32) for _ in range(16)]
    # AsyncVectorEnv is slow: a tenth of the steps keeps the run short, the rate is the same.
    n = max(1, args.steps // args.envs // 10)
    timed(env.step, actions, max(1, n // 10))
    rate = statistics.median(timed(env.step, actions, n) for _ in range(args.rounds)) * args.envs
    env.close()
    return rate


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=16, help="envs per batch (default 16)")
    p.add_argument("--threads", type=int, default=2, help="simulation threads (default 2)")
    p.add_argument("--steps", type=int, default=32_000, help="env steps per round (default 32000)")
    p.add_argument("--rounds", type=int, default=5, help="timed rounds (default 5; the median is reported)")
    p.add_argument("--libraries", default="official,debian",
                   help="ferrogym's MuJoCo 2.2.2 libraries, one column each: official, debian or a folder holding "
                        "a libmujoco.so.2.2.2 (default official,debian)")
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
    libraries = [x.strip() for x in args.libraries.split(",") if x.strip()]
    if not libraries:
        raise SystemExit("--libraries names none")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        models_dir = pathlib.Path(tmp)
        for name in names:
            shutil.copy(gym_assets() / MODELS[name][0], models_dir)
            pool = envpool_column(name, args) if have_envpool() else None
            here = in_python_column(models_dir, name, args) if have_in_python() else None
            ours: dict[str, list[dict]] = {lib: [] for lib in libraries}
            theirs, in_python = [], []
            for r in range(args.rounds):
                for lib in libraries:
                    ours[lib].append(ferrogym_round(models_dir, name, lib, args))
                if here is not None:
                    in_python.append(here.round())
                if pool is not None:
                    theirs.append(pool.round())
                print(f"{name} round {r + 1}/{args.rounds}: "
                      + ", ".join(f"{lib} {ours[lib][-1]['env_steps_per_s']:.0f}" for lib in libraries)
                      + (f", in Python {in_python[-1]:.0f}" if in_python else "")
                      + (f", EnvPool {theirs[-1]:.0f}" if theirs else "") + " env steps/s", file=sys.stderr, flush=True)
            for column in (pool, here):
                if column is not None:
                    column.close()
            row = {"model": name, "ferrogym": {lib: median_row(ours[lib]) for lib in libraries},
                   "ferrogym_rounds": ours, "envpool": statistics.median(theirs) if theirs else None,
                   "envpool_rounds": theirs}
            # Per-round ratios against EnvPool (the rounds are interleaved), medians.
            row["vs_envpool"] = {lib: statistics.median(o["env_steps_per_s"] / e for o, e in zip(ours[lib], theirs))
                                 for lib in libraries} if theirs else None
            if in_python:
                lib0 = libraries[0]
                row["in_python"] = statistics.median(in_python)
                row["in_python_rounds"] = in_python
                # Per round, against `ferrogym bench` on the first library and against EnvPool.
                row["in_python_vs_bench"] = statistics.median(
                    p / o["env_steps_per_s"] for p, o in zip(in_python, ours[lib0]))
                row["in_python_vs_envpool"] = (statistics.median(p / e for p, e in zip(in_python, theirs))
                                               if theirs else None)
            row["async_vector_env"] = None if args.no_async else async_rate(name, args)
            rows.append(row)
    print(f"env steps/s, {args.envs} envs, {args.threads} threads (median of {args.rounds} interleaved rounds)")
    print(f"{'model':<12} " + " ".join(f"{'ferrogym ' + lib:>18} {'limit':>8}" for lib in libraries)
          + f" {'EnvPool':>9} {'Async':>8} " + " ".join(f"{'vs EnvPool (' + lib + ')':>20}" for lib in libraries))
    for r in rows:
        fmt = lambda x, w: f"{x:>{w}.0f}" if x else f"{'—':>{w}}"  # noqa: E731
        cells = " ".join(f"{fmt(r['ferrogym'][lib]['env_steps_per_s'], 18)} "
                         f"{fmt(r['ferrogym'][lib]['limit_env_steps_per_s'], 8)}" for lib in libraries)
        ratios = [f"{r['vs_envpool'][lib]:.2f}×" if r["vs_envpool"] else "—" for lib in libraries]
        vs = " ".join(f"{x:>20}" for x in ratios)
        print(f"{r['model']:<12} {cells} {fmt(r['envpool'], 9)} {fmt(r['async_vector_env'], 8)} {vs}")
    print("limit: raw mj_step of the same model, states and actions on the same threads, on that library "
          "(env steps/s)")
    for r in rows:
        if "in_python" in r:
            vs = f", {r['in_python_vs_envpool']:.2f}× EnvPool" if r["in_python_vs_envpool"] else ""
            print(f"{r['model']:<12} in this Python process (ferrogym.make_vec): {r['in_python']:.0f} env steps/s, "
                  f"{r['in_python_vs_bench']:.3f} of ferrogym bench ({libraries[0]}){vs}")
    if any(r["envpool"] is None for r in rows):
        print("EnvPool is not installed: rerun with --install-envpool")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
