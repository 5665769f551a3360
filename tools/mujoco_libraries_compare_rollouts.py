"""How far the two MuJoCo 2.2.2 libraries drift apart, and that each is deterministic on its own.

    .venv/bin/python tools/mujoco_libraries_compare_rollouts.py [--steps 200] [--envs 4] [--json F]
        [--against debian|FOLDER]

For every registered env (default config) and Gymnasium's Ant, HalfCheetah, Hopper and Humanoid
(through the mjcf env), runs `ferrogym rollout ENV --steps S --num-envs N --seed 0` with random
actions three times: on the official build with 1 worker thread, on the official build with 2,
and on Debian's build (or `--against`'s library: a folder holding a libmujoco.so.2.2.2) with 2
and 1 (FERROGYM_MUJOCO). The first two must be bit-identical (determinism
does not depend on threads or layout); the table gives, per env, whether the two libraries agree
byte for byte (every array of the rollout archive, with the envs' physics snapshots — qpos, qvel,
act, warmstart... as f64 — every --save-every steps), the largest absolute and relative
difference over the float arrays (observations, rewards, ...), and the first step at which any
value differs. Relative differences are taken against max(|a|, |b|, 1e-9).
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "clients/python"))
from ferrogym.launch import find_binary  # noqa: E402

GYM = {"Ant": ("ant.xml", 5, "torso"), "HalfCheetah": ("half_cheetah.xml", 5, "torso"),
       "Hopper": ("hopper.xml", 4, "torso"), "Humanoid": ("humanoid.xml", 5, "torso")}


def rollout(env_args: list[str], library: str, threads: int, out: pathlib.Path, args) -> dict[str, np.ndarray]:
    cmd = [find_binary(), "rollout", *env_args, "--steps", str(args.steps), "--num-envs", str(args.envs),
           "--threads", str(threads), "--seed", "0", "--policy", "random", "--save-states", "--save-every",
           str(args.save_every), "--out", str(out)]
    subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT,
                   env=dict(os.environ, FERROGYM_MUJOCO=library))
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def first_step_differing(a: dict, b: dict) -> int | None:
    """The first step index at which any per-step float array differs (arrays are [steps, envs, ...])."""
    first = None
    for k, x in a.items():
        y = b.get(k)
        if y is None or x.shape != y.shape or not np.issubdtype(x.dtype, np.floating) or x.ndim < 1:
            continue
        rows = np.flatnonzero(np.any((x != y).reshape(x.shape[0], -1), axis=1))
        if rows.size:
            first = int(rows[0]) if first is None else min(first, int(rows[0]))
    return first


def differences(a: dict, b: dict) -> tuple[float, float]:
    abs_max = rel_max = 0.0
    for k, x in a.items():
        y = b.get(k)
        if y is None or x.shape != y.shape or not np.issubdtype(x.dtype, np.floating):
            continue
        x, y = x.astype(np.float64), y.astype(np.float64)
        finite = np.isfinite(x) & np.isfinite(y)
        d = np.abs(x - y)[finite]
        if d.size:
            abs_max = max(abs_max, float(d.max()))
            scale = np.maximum(np.maximum(np.abs(x), np.abs(y))[finite], 1e-9)
            rel_max = max(rel_max, float((d / scale).max()))
    return abs_max, rel_max


def identical(a: dict, b: dict) -> bool:
    def same(x, y):
        if np.issubdtype(x.dtype, np.floating):
            return np.array_equal(x, y, equal_nan=True)
        return np.array_equal(x, y)

    return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=200, help="env steps per env (default 200)")
    p.add_argument("--envs", type=int, default=4, help="envs per rollout (default 4)")
    p.add_argument("--save-every", type=int, default=10,
                   help="steps between the physics snapshots compared byte for byte (default 10)")
    p.add_argument("--json", help="also write the table to this file")
    p.add_argument("--against", default="debian",
                   help="the library compared with the official build: debian (default) or a folder holding a "
                        "libmujoco.so.2.2.2, e.g. one built by tools/mujoco_build_from_source.sh")
    args = p.parse_args()
    listed = json.loads(subprocess.run([find_binary(), "envs", "--json"], check=True, capture_output=True, cwd=ROOT,
                                       text=True).stdout)
    cases = [(e["id"], [e["id"]]) for e in listed]
    assets = pathlib.Path(importlib.util.find_spec("gymnasium").submodule_search_locations[0]) / "envs/mujoco/assets"
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        models = tmp / "models"
        models.mkdir()
        for name, (xml, skip, body) in GYM.items():
            shutil.copy(assets / xml, models)
            cases.append((name, ["mjcf", "--models-dir", str(models), "--set", f"model={xml}", "--set",
                                 f"frame_skip={skip}", "--set", f"forward_body={body}"]))
        for name, env_args in cases:
            one = rollout(env_args, "official", 1, tmp / "a.npz", args)
            two = rollout(env_args, "official", 2, tmp / "b.npz", args)
            deb = rollout(env_args, args.against, 2, tmp / "c.npz", args)
            deb1 = rollout(env_args, args.against, 1, tmp / "d.npz", args)
            abs_max, rel_max = differences(two, deb)
            row = {"env": name, "official_threads_bit_identical": identical(one, two),
                   "debian_threads_bit_identical": identical(deb, deb1), "libraries_bit_identical": identical(two, deb),
                   "max_abs_difference": abs_max, "max_rel_difference": rel_max,
                   "first_differing_step": first_step_differing(two, deb)}
            rows.append(row)
            print(f"{name}: {row}", file=sys.stderr, flush=True)
    print(f"{args.envs} envs × {args.steps} steps, random actions, seed 0: official (AVX) against {args.against}")
    print(f"{'env':<14} {'same lib, 1 vs 2 threads':>25} {'across libraries':>17} {'max abs diff':>13} "
          f"{'max rel diff':>13} {'first diff step':>16}")
    for r in rows:
        same = "identical" if r["official_threads_bit_identical"] and r["debian_threads_bit_identical"] else "DIFFER"
        across = "identical" if r["libraries_bit_identical"] else "differ"
        first = "—" if r["first_differing_step"] is None else str(r["first_differing_step"])
        print(f"{r['env']:<14} {same:>25} {across:>17} {r['max_abs_difference']:>13.3g} {r['max_rel_difference']:>13.3g}"
              f" {first:>16}")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=1) + "\n")
    if not all(r["official_threads_bit_identical"] and r["debian_threads_bit_identical"] for r in rows):
        raise SystemExit("a library gave different results on 1 and 2 threads")


if __name__ == "__main__":
    main()
