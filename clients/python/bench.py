"""RemoteVectorEnv throughput beside the server's in-process figure and the alternative a user
would pick: Gymnasium's AsyncVectorEnv over the same robosuite Panda MJCF stepped by the `mujoco`
Python package at the same control rate (50 physics steps of 2 ms per action).

    python clients/python/bench.py [--num-envs 16] [--steps 200] [--rounds 7]

Each round times, in turn: RemoteVectorEnv over grpcio, RemoteVectorEnv over the extension's Rust
gRPC client (transport="native"), the in-process Python backend (`ferrogym.make_vec`, the
extension's engine in this process), then `ferrogym bench --grpc` on the same server (in-process
Rust and the Rust gRPC client), so drifts in the machine's speed hit every column alike; ratios
are per round. Beside them: the client process's CPU per step (grpc's threads included) and the
round trip of a 1-env cart-pole step on each path, the fixed cost every call pays. The columns
that need the extension are left out where it is not built. Prints one table; --json prints one
JSON object instead.
"""
import argparse
import importlib.util
import json
import os
import pathlib
import re
import subprocess
import sys
import time
from typing import Optional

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


def med(values) -> float:
    return float(np.median(values))


def process_cpu_s() -> float:
    """CPU seconds of this process over all its threads (grpc's included), in nanoseconds'
    precision from /proc (os.times() counts in 10 ms ticks)."""
    total = 0
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/schedstat") as f:
                total += int(f.read().split()[0])
        except OSError:  # the thread ended meanwhile
            pass
    return total / 1e9


def time_vector(envs, steps, seed=0):
    """(env steps/s, this process's CPU ms per vector step) over `steps` random steps."""
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps,) + envs.action_space.shape).astype(np.float32)
    envs.reset(seed=seed)
    for a in actions[:3]:
        envs.step(a)
    c0, t0 = process_cpu_s(), time.perf_counter()
    for a in actions:
        envs.step(a)
    wall, cpu = time.perf_counter() - t0, process_cpu_s() - c0
    return steps * envs.num_envs / wall, cpu / steps * 1e3


CART_POLE_1 = {"frame_skip": 1, "max_episode_steps": 1_000_000}


def local_round_trip_us(calls: int = 20000) -> float:
    """Mean µs of one step of a 1-env cart-pole (1 physics step) in this process."""
    v = ferrogym.make_vec("mjcf", num_envs=1, num_threads=1, seed=0, **CART_POLE_1)
    a = np.zeros((1,) + v.single_action_space.shape, np.float32)
    v.reset()
    for _ in range(200):
        v.step(a)
    t0 = time.perf_counter()
    for _ in range(calls):
        v.step(a)
    dt = (time.perf_counter() - t0) / calls * 1e6
    v.close()
    return dt


def round_trip_us(address: str, calls: int = 2000, transport: str = "grpcio") -> float:
    """Mean µs of one sync Step of 1 cart-pole env (1 physics step), as the Rust client's figure."""
    with ferrogym.Client(address, transport=transport) as client, client.create_session(
            "mjcf", 1, config=CART_POLE_1) as s:
        s.reset(seed=0)
        a = np.zeros((1,) + s.spec.action_space.shape, np.float32)
        for _ in range(50):
            s.step_all_raw(a)
        t0 = time.perf_counter()
        for _ in range(calls):
            s.step_all_raw(a)
        return (time.perf_counter() - t0) / calls * 1e6


def sb3_seconds(steps: int, n: int, threads: int, address: Optional[str], transport: str = "auto") -> float:
    """Wall seconds of Stable-Baselines3 PPO learning `steps` env steps of Task 1 on n envs, on
    the local backend (address None) or a server (over `transport`); the same seed everywhere, so
    every backend trains the same policy on the same trajectories."""
    import torch
    from stable_baselines3 import PPO

    from ferrogym.sb3 import FerroGymVecEnv

    torch.set_num_threads(1)
    if address is None:
        env = FerroGymVecEnv("panda-reach", num_envs=n, local=True, num_threads=threads, task="task1")
    else:
        env = FerroGymVecEnv("panda-reach", num_envs=n, address=address, threads=threads, transport=transport,
                             task="task1")
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=256, n_epochs=4, seed=0, device="cpu", verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    dt = time.perf_counter() - t0
    env.close()
    return dt


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=200, help="vector steps per measurement")
    p.add_argument("--threads", type=int, default=0, help="server simulation threads (0: all cores)")
    p.add_argument("--rounds", type=int, default=7, help="interleaved rounds (medians are reported)")
    p.add_argument("--skip-async", action="store_true", help="skip the AsyncVectorEnv comparison")
    p.add_argument("--sb3-steps", type=int, default=0,
                   help="also time SB3 PPO learning this many env steps of Task 1 on each backend (0: skip)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args()
    n = args.num_envs
    binary = find_binary()
    native = ferrogym.client.native_transport_available()
    local = ferrogym.local.available()
    remote, remote_native, in_python, rust = [], [], [], []
    with ferrogym.LocalServer(binary=binary) as server:
        venv = ferrogym.RemoteVectorEnv("panda-reach", num_envs=n, address=server.address, threads=args.threads,
                                        transport="grpcio")
        nvenv = (ferrogym.RemoteVectorEnv("panda-reach", num_envs=n, address=server.address, threads=args.threads,
                                          transport="native") if native else None)
        lvenv = ferrogym.make_vec("panda-reach", num_envs=n, num_threads=args.threads) if local else None
        for k in range(args.rounds):
            print(f"round {k + 1}/{args.rounds}", file=sys.stderr, flush=True)
            remote.append(time_vector(venv, args.steps) + (round_trip_us(server.address),))
            if nvenv is not None:
                remote_native.append(time_vector(nvenv, args.steps) + (round_trip_us(server.address, transport="native"),))
            if lvenv is not None:
                in_python.append(time_vector(lvenv, args.steps) + (local_round_trip_us(),))
            # In-process and the Rust gRPC client on the same server, interleaved likewise.
            out = subprocess.run([binary, "bench", "panda-reach", "--num-envs", str(n), "--threads", str(args.threads),
                                  "--steps", str(args.steps), "--rounds", "1", "--json", "--grpc", server.address],
                                 capture_output=True, text=True, check=True, cwd=server.cwd)
            rust.append(json.loads(out.stdout))
        threads = venv.session.threads
        for v in (venv, nvenv, lvenv):
            if v is not None:
                v.close()
        sb3 = {}
        if args.sb3_steps:
            paths = [("grpcio", server.address, "grpcio")]
            paths += [("native", server.address, "native")] if native else []
            paths += [("in_python", None, "auto")] if local else []
            for name, addr, transport in paths:
                print(f"SB3 PPO, {args.sb3_steps} steps, {name}", file=sys.stderr, flush=True)
                sb3[name] = sb3_seconds(args.sb3_steps, n, args.threads, addr, transport)
    rates, cpu_ms, rtt = (np.array(c) for c in zip(*remote))
    inproc = np.array([r["in_process_env_steps_per_s"] for r in rust])
    result = {
        "num_envs": n,
        "server_threads": threads,
        "rounds": args.rounds,
        "in_process_env_steps_per_s": med(inproc),
        "remote_vector_env_steps_per_s": med(rates),
        "ratio": med(rates / inproc),
        "rust_client_env_steps_per_s": med([r["grpc_env_steps_per_s"] for r in rust]),
        "rust_client_ratio": med([r["grpc_env_steps_per_s"] / r["in_process_env_steps_per_s"] for r in rust]),
        "in_process_ms_per_step": med(n / inproc * 1e3),
        "remote_ms_per_step": med(n / rates * 1e3),
        "client_cpu_ms_per_step": med(cpu_ms),
        "python_round_trip_us": med(rtt),
        "rust_round_trip_us": med([r["round_trip_us"] for r in rust]),
        "in_process_cheap_step_us": med([r["in_process_step_us"] for r in rust]),
        "binary": binary,
    }
    for name, rows in (("native", remote_native), ("in_python", in_python)):
        if rows:
            r_rates, r_cpu, r_rtt = (np.array(c) for c in zip(*rows))
            result[f"{name}_env_steps_per_s"] = med(r_rates)
            result[f"{name}_ratio"] = med(r_rates / inproc)
            result[f"{name}_client_cpu_ms_per_step"] = med(r_cpu)
            result[f"{name}_round_trip_us"] = med(r_rtt)
    if sb3:
        result["sb3_ppo_steps"] = args.sb3_steps
        result["sb3_ppo_seconds"] = sb3
    if not args.skip_async:
        xml = physics_xml()
        envs = gym.vector.AsyncVectorEnv([make_mujoco_panda(xml) for _ in range(n)])
        result["async_vector_env_steps_per_s"] = med([time_vector(envs, args.steps)[0] for _ in range(args.rounds)])
        envs.close()
        import mujoco

        result["mujoco_python_version"] = mujoco.__version__
    if args.json:
        print(json.dumps(result))
        return
    r = result
    print(f"panda-reach, {n} envs, {threads} server threads, 50 physics steps per env step, "
          f"median of {args.rounds} interleaved rounds ({binary})")
    print(f"  ferrogym in-process (ferrogym bench)   {r['in_process_env_steps_per_s']:8.0f} env steps/s"
          f"   {r['in_process_ms_per_step']:.2f} ms per vector step")
    print(f"  RemoteVectorEnv (Python, grpcio)       {r['remote_vector_env_steps_per_s']:8.0f} env steps/s"
          f"   ratio {r['ratio']:.3f}   {r['remote_ms_per_step']:.2f} ms per step,"
          f" {r['client_cpu_ms_per_step']:.2f} ms of it client CPU")
    if "native_env_steps_per_s" in r:
        print(f"  RemoteVectorEnv (Python, native/tonic) {r['native_env_steps_per_s']:8.0f} env steps/s"
              f"   ratio {r['native_ratio']:.3f}   {r['native_client_cpu_ms_per_step']:.2f} ms of client CPU per step")
    if "in_python_env_steps_per_s" in r:
        print(f"  make_vec in this process (extension)   {r['in_python_env_steps_per_s']:8.0f} env steps/s"
              f"   ratio {r['in_python_ratio']:.3f}")
    print(f"  Rust client (tonic)                    {r['rust_client_env_steps_per_s']:8.0f} env steps/s"
          f"   ratio {r['rust_client_ratio']:.3f}")
    paths = [f"Python/grpcio {r['python_round_trip_us']:.0f} µs"]
    if "native_round_trip_us" in r:
        paths.append(f"Python/native {r['native_round_trip_us']:.0f} µs")
    paths.append(f"Rust {r['rust_round_trip_us']:.0f} µs")
    if "in_python_round_trip_us" in r:
        paths.append(f"in this process {r['in_python_round_trip_us']:.1f} µs")
    print(f"  round trip of a 1-env cart-pole step:  {', '.join(paths)} "
          f"(the step itself {r['in_process_cheap_step_us']:.1f} µs in ferrogym bench)")
    if "sb3_ppo_seconds" in r:
        print(f"  SB3 PPO, {r['sb3_ppo_steps']} env steps of Task 1: "
              + ", ".join(f"{k} {v:.1f} s" for k, v in r["sb3_ppo_seconds"].items()))
    if "async_vector_env_steps_per_s" in r:
        print(f"  Gymnasium AsyncVectorEnv + mujoco {r['mujoco_python_version']:<5} "
              f"{r['async_vector_env_steps_per_s']:8.0f} env steps/s   ({n} worker processes)")


if __name__ == "__main__":
    main()
