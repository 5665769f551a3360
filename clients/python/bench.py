"""RemoteVectorEnv throughput beside the server's in-process figure and the alternative a user
would pick: Gymnasium's AsyncVectorEnv over the same robosuite Panda MJCF stepped by the `mujoco`
Python package at the same control rate (50 physics steps of 2 ms per action).

    python clients/python/bench.py [--num-envs 16] [--steps 200]

Prints one table; --json prints one JSON object instead.
"""
import argparse
import importlib.util
import json
import pathlib
import re
import subprocess
import time

import gymnasium as gym
import numpy as np

import ferrogym
from ferrogym.launch import find_binary

TORQUE_LIMITS = np.array([80, 80, 80, 80, 80, 12, 12], dtype=np.float64)


def robosuite_panda_xml() -> pathlib.Path:
    spec = importlib.util.find_spec("robosuite")
    if spec is None:
        raise SystemExit("robosuite is not installed (scripts/setup.sh installs it)")
    return pathlib.Path(spec.submodule_search_locations[0]) / "models/assets/robots/panda/robot.xml"


def physics_xml() -> str:
    """robot.xml without its visual-only mesh geoms (ferrogym drops them too), absolute meshdir."""
    path = robosuite_panda_xml()
    lines = []
    for line in path.read_text().splitlines():
        t = line.strip()
        if t.startswith("<geom") and 'group="1"' in t and 'contype="0"' in t:
            continue
        if (t.startswith("<mesh") and "obj_meshes/" in t) or t.startswith("<material"):
            continue
        if t.startswith("<compiler"):
            line = f'<compiler angle="radian" meshdir="{path.parent}/"/><option timestep="0.002"/>'
        lines.append(line)
    return "\n".join(lines)


class MujocoPanda(gym.Env):
    """The user's own alternative: torque control plus MuJoCo's bias forces as gravity
    compensation, 50 substeps per action, observations as ferrogym's (scaled joint state)."""

    def __init__(self, xml: str):
        import mujoco

        self.mujoco = mujoco
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.model.dof_frictionloss[:] = 0.1
        self.model.dof_armature[:] = [5.0 / (i + 1) for i in range(7)]
        self.data = mujoco.MjData(self.model)
        self.observation_space = gym.spaces.Box(0, 1, (14,), np.float32)
        self.action_space = gym.spaces.Box(-1, 1, (7,), np.float32)
        self.lo, self.hi = self.model.jnt_range[:, 0], self.model.jnt_range[:, 1]
        self.t = 0

    def _obs(self):
        q = (self.data.qpos - self.lo) / (self.hi - self.lo)
        v = (self.data.qvel + 2.5) / 5.0
        return np.clip(np.concatenate([q, v]), 0, 1).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = [0, np.pi / 16, 0, -5 * np.pi / 6, 0, np.pi - 0.2, np.pi / 4]
        self.data.qpos[:] += self.np_random.normal(0, 0.02, 7)
        self.mujoco.mj_forward(self.model, self.data)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        u = np.clip(action, -1, 1) * TORQUE_LIMITS
        for _ in range(50):
            self.mujoco.mj_step1(self.model, self.data)
            self.data.ctrl[:] = np.clip(self.data.qfrc_bias + u, -TORQUE_LIMITS, TORQUE_LIMITS)
            self.mujoco.mj_step2(self.model, self.data)
        self.t += 1
        return self._obs(), 0.0, False, self.t >= 500, {}


def make_mujoco_panda(xml):
    return lambda: MujocoPanda(xml)


def time_vector(envs, steps, seed=0):
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps,) + envs.action_space.shape).astype(np.float32)
    envs.reset(seed=seed)
    for a in actions[:3]:
        envs.step(a)
    t0 = time.perf_counter()
    for a in actions:
        envs.step(a)
    return steps * envs.num_envs / (time.perf_counter() - t0)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=200, help="vector steps per measurement")
    p.add_argument("--threads", type=int, default=0, help="server simulation threads (0: all cores)")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--skip-async", action="store_true", help="skip the AsyncVectorEnv comparison")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    n = args.num_envs
    binary = find_binary()
    remote_rates, inproc_rates = [], []
    with ferrogym.LocalServer(binary=binary) as server:
        venv = ferrogym.RemoteVectorEnv("panda-reach", num_envs=n, address=server.address, threads=args.threads)
        for _ in range(args.rounds):
            remote_rates.append(time_vector(venv, args.steps))
            out = subprocess.run([binary, "bench", "panda-reach", "--num-envs", str(n), "--threads", str(args.threads),
                                  "--steps", str(args.steps), "--rounds", "1", "--json"],
                                 capture_output=True, text=True, check=True, cwd=server.cwd)
            inproc_rates.append(json.loads(out.stdout)["env_steps_per_s"])
        threads = venv.session.threads
        venv.close()
    result = {
        "num_envs": n,
        "server_threads": threads,
        "remote_vector_env_steps_per_s": float(np.median(remote_rates)),
        "in_process_env_steps_per_s": float(np.median(inproc_rates)),
        "ratio": float(np.median(np.array(remote_rates) / np.array(inproc_rates))),
        "binary": binary,
    }
    if not args.skip_async:
        xml = physics_xml()
        envs = gym.vector.AsyncVectorEnv([make_mujoco_panda(xml) for _ in range(n)])
        result["async_vector_env_steps_per_s"] = float(np.median([time_vector(envs, args.steps) for _ in range(args.rounds)]))
        envs.close()
        import mujoco

        result["mujoco_python_version"] = mujoco.__version__
    if args.json:
        print(json.dumps(result))
        return
    print(f"panda-reach, {n} envs, 50 physics steps per env step ({binary})")
    print(f"  ferrogym in-process (ferrogym bench)   {result['in_process_env_steps_per_s']:10.0f} env steps/s")
    print(f"  RemoteVectorEnv over gRPC              {result['remote_vector_env_steps_per_s']:10.0f} env steps/s"
          f"   ratio {result['ratio']:.3f} of in-process")
    if "async_vector_env_steps_per_s" in result:
        print(f"  Gymnasium AsyncVectorEnv + mujoco {result['mujoco_python_version']:<5} "
              f"{result['async_vector_env_steps_per_s']:10.0f} env steps/s   ({n} worker processes)")


if __name__ == "__main__":
    main()
