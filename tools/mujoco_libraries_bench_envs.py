"""Every registered env's batch speed on each MuJoCo 2.2.2 library, beside raw mj_step.

    .venv/bin/python tools/mujoco_libraries_bench_envs.py [--envs 16] [--threads 2] [--rounds 5] [--json F]

For each env of `ferrogym envs` (default config) and each library (FERROGYM_MUJOCO=official, then
debian), runs `ferrogym bench ENV --this-library-only`: the batch and, alternated with it in each
round, raw mj_step of the same model, states and actions on the same threads on that library.
The rounds of the two libraries are interleaved (one bench round on each, in turn), so a drifting
machine slows both alike. Prints env steps/s, the limit, the ratio per library and the speed-up;
run it on a quiet machine.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "clients/python"))
from ferrogym.launch import find_binary  # noqa: E402

LIBRARIES = ("official", "debian")


def bench_round(env: str, library: str, args) -> dict:
    cmd = [find_binary(), "bench", env, "--num-envs", str(args.envs), "--threads", str(args.threads), "--steps",
           str(args.steps), "--rounds", "1", "--this-library-only", "--json"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT,
                         env=dict(os.environ, FERROGYM_MUJOCO=library)).stdout
    doc = json.loads(out)
    assert doc["mujoco_library"] == library, doc
    return doc


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=16, help="envs per batch (default 16)")
    p.add_argument("--threads", type=int, default=2, help="worker threads (default 2)")
    p.add_argument("--steps", type=int, default=100, help="env steps per env per round (default 100)")
    p.add_argument("--rounds", type=int, default=5, help="rounds per library (default 5; medians)")
    p.add_argument("--only", help="comma-separated env ids (default: every registered env)")
    p.add_argument("--json", help="also write every figure to this file")
    args = p.parse_args()
    listed = json.loads(subprocess.run([find_binary(), "envs", "--json"], check=True, capture_output=True,
                                       text=True, cwd=ROOT).stdout)
    ids = [e["id"] for e in listed]
    if args.only:
        ids = [i for i in args.only.split(",") if i]
    rows = []
    for env in ids:
        rounds = {lib: [] for lib in LIBRARIES}
        for r in range(args.rounds):
            for lib in LIBRARIES:
                rounds[lib].append(bench_round(env, lib, args))
            print(f"{env} round {r + 1}/{args.rounds}: " + ", ".join(
                f"{lib} {rounds[lib][-1]['env_steps_per_s']:.0f}" for lib in LIBRARIES), file=sys.stderr, flush=True)
        row = {"env": env, "physics_steps_per_env_step": rounds[LIBRARIES[0]][0]["physics_steps_per_env_step"]}
        for lib in LIBRARIES:
            rs = rounds[lib]
            row[lib] = {"env_steps_per_s": statistics.median(x["env_steps_per_s"] for x in rs),
                        "limit_physics_steps_per_s": statistics.median(x["limit_physics_steps_per_s"] for x in rs),
                        "ratio": statistics.median(x["ratio"] for x in rs),
                        "own_ratio": statistics.median(x["own_ratio"] for x in rs)}
        row["speedup"] = row["official"]["env_steps_per_s"] / row["debian"]["env_steps_per_s"]
        row["fastest_limit_physics_steps_per_s"] = max(row[lib]["limit_physics_steps_per_s"] for lib in LIBRARIES)
        rows.append(row)
    print(f"{args.envs} envs, {args.threads} threads, median of {args.rounds} interleaved rounds; "
          "limit = raw mj_step on the same library (physics steps/s)")
    print(f"{'env':<16} {'official env/s':>14} {'limit':>9} {'ratio':>6} {'debian env/s':>13} {'limit':>9} "
          f"{'ratio':>6} {'speed-up':>9}")
    for r in rows:
        o, d = r["official"], r["debian"]
        print(f"{r['env']:<16} {o['env_steps_per_s']:>14.0f} {o['limit_physics_steps_per_s']:>9.0f} {o['ratio']:>6.3f} "
              f"{d['env_steps_per_s']:>13.0f} {d['limit_physics_steps_per_s']:>9.0f} {d['ratio']:>6.3f} "
              f"{r['speedup']:>8.2f}×")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
