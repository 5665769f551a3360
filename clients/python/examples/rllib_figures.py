"""Figures of ferrogym under Ray RLlib, on this machine (run it on a quiet one):

1. RLlib PPO on Task 1 (panda-reach, task1): mean episode return against env steps, beside
   `ferrogym train panda-reach` at equal steps.
2. Sampling throughput of K env runners with one server vs two servers.
3. Per-runner overhead: a runner's sampling rate against stepping the same session directly
   (random actions, no Ray), the runners' start-up time and memory.

    python clients/python/examples/rllib_figures.py --steps 200000 --out results/rllib

Writes OUT/figures.json (every number), OUT/return_vs_steps.png, OUT/throughput.png and the
ferrogym train run under OUT/ferrogym-train/. Both learners get `ferrogym train`'s PPO defaults
where RLlib has the knob: 8 envs (2 runners × 4) × 256 steps per iteration, 10 epochs of
minibatches of 64, Adam lr 3e-4 annealed linearly to 0, γ 0.99, λ 0.95, clip 0.2, no entropy
bonus, value coefficient 0.5, gradient-norm clip 0.5, 64×64 tanh actor and critic, observations
normalised (RLlib's MeanStdFilter). RLlib has no reward normalisation (ferrogym train has) and
no clip of the value around its old estimate; its value-loss clip is off here (see `ppo`), since
RLlib's default of 10 on unnormalised returns of 10^4 starves the critic. The return at a step:
for ferrogym train the mean of the last 20 episodes (episodes.csv) that ended by then; for RLlib
its `episode_return_mean` (a window of 20 episodes, split over the runners).

Run time on the 2-core machine (estimated from short runs): about 4 minutes of throughput runs
(3 rounds of 8192 steps per runner, 4 set-ups), then 200 000 steps of RLlib PPO (about 7
minutes: some 2.5 s of sampling and 2 s of learning per 2048-step iteration) and of ferrogym
train (about 3 minutes): about 15 minutes in all.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import pathlib
import resource
import subprocess
import time
from typing import Any

import numpy as np

import ferrogym
from ferrogym import ray_cluster, rllib
from ferrogym.launch import find_binary

WINDOW = 20  # episodes in the mean return, both learners


def ppo(addresses, args, runners: int, envs: int, total_steps: int):
    """RLlib PPO with ferrogym train's defaults (see the module docstring)."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    config = rllib.ppo_config("ferrogym/PandaReach-v0", addresses, num_env_runners=runners,
                              num_envs_per_env_runner=envs,
                              env_config={"task": "task1", "max_episode_steps": args.max_episode_steps})
    batch = runners * envs * args.rollout
    return (config
            .training(train_batch_size=batch, minibatch_size=64, num_epochs=10,
                      lr=[[0, 3e-4], [max(1, total_steps), 0.0]], gamma=0.99, lambda_=0.95,
                      clip_param=0.2, entropy_coeff=0.0, vf_loss_coeff=0.5, grad_clip=0.5,
                      grad_clip_by="global_norm", use_kl_loss=False,
                      # RLlib clips the value *loss* at vf_clip_param (default 10): with
                      # unnormalised returns of 10^4 that starves the critic. No clip.
                      vf_clip_param=float("inf"))
            .env_runners(rollout_fragment_length=args.rollout, sample_timeout_s=600,
                         env_to_module_connector=lambda env, spaces=None, device=None: MeanStdFilter())
            .rl_module(model_config={"fcnet_hiddens": [64, 64], "fcnet_activation": "tanh",
                                     "vf_share_layers": False})
            .reporting(metrics_num_episodes_for_smoothing=WINDOW)
            .learners(num_learners=0)
            .debugging(seed=args.seed))


def rllib_curve(addresses, args) -> list[dict[str, float]]:
    algo = ppo(addresses, args, 2, 4, args.steps).build_algo()
    rows = []
    try:
        while not rows or rows[-1]["env_steps"] < args.steps:
            t = time.perf_counter()
            er = algo.train()["env_runners"]
            rows.append({"env_steps": float(er["num_env_steps_sampled_lifetime"]),
                         "return_mean": float(er.get("episode_return_mean", float("nan"))),
                         "episodes": float(er.get("num_episodes_lifetime", 0)),
                         "seconds": time.perf_counter() - t})
            print(f"rllib: {rows[-1]}", flush=True)
    finally:
        algo.stop()
    return rows


def ferrogym_train_curve(args, out: pathlib.Path, at_steps: list[float]) -> dict[str, Any]:
    run = out / "ferrogym-train"
    t = time.perf_counter()
    subprocess.run([find_binary(), "train", "panda-reach", "--total-steps", str(args.steps), "--out", str(run),
                    "--seed", str(args.seed), "--hp", f"n_steps={args.rollout}", "--set", "task=task1",
                    "--set", f"max_episode_steps={args.max_episode_steps}"], check=True)
    seconds = time.perf_counter() - t
    steps, returns = [], []
    with open(run / "episodes.csv") as f:
        for row in csv.DictReader(f):
            steps.append(float(row["global_step"]))
            returns.append(float(row["episode_return"]))
    order = np.argsort(steps, kind="stable")
    steps, returns = np.asarray(steps)[order], np.asarray(returns)[order]
    curve = []
    for s in at_steps:
        done = returns[steps <= s][-WINDOW:]
        curve.append(float(done.mean()) if len(done) else float("nan"))
    return {"seconds": seconds, "return_mean_at_rllib_steps": curve, "episodes": int(len(returns))}


def sampling_rate(addresses, args, runners: int, envs: int) -> dict[str, float]:
    """Env steps per second of `runners` runners sampling together (policy inference included,
    no learning): the median of `--repeats` rounds after a warm-up round; and the build time of
    the algorithm."""
    t = time.perf_counter()
    algo = ppo(addresses, args, runners, envs, 10**9).build_algo()
    build_s = time.perf_counter() - t
    try:
        group = algo.env_runner_group
        n = args.sample_steps
        group.foreach_env_runner(lambda r: len(r.sample(num_timesteps=n // 4)), local_env_runner=False)
        rates = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            group.foreach_env_runner(lambda r: len(r.sample(num_timesteps=n)), local_env_runner=False)
            rates.append(runners * n / (time.perf_counter() - t))
        rss = group.foreach_env_runner(lambda r: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                                       local_env_runner=False)
        where = group.foreach_env_runner(lambda r: r.server_address, local_env_runner=False)
    finally:
        algo.stop()
    return {"runners": runners, "envs_per_runner": envs, "env_steps_per_s": float(np.median(rates)),
            "env_steps_per_s_rounds": rates,
            "build_s": build_s, "runner_max_rss_mb": float(np.mean(rss)), "servers_used": len(set(where))}


def direct_rate(address: str, envs: int, steps: int, max_episode_steps: int, repeats: int) -> float:
    """Env steps per second stepping one session of `envs` envs with random actions (no Ray), the
    median of `repeats` rounds."""
    with ferrogym.RemoteVectorEnv("panda-reach", num_envs=envs, address=address, task="task1",
                                  max_episode_steps=max_episode_steps) as env:
        env.reset(seed=0)
        actions = [env.action_space.sample() for _ in range(16)]
        for k in range(16):
            env.step(actions[k])
        n = max(1, steps // envs)
        rates = []
        for _ in range(repeats):
            t = time.perf_counter()
            for k in range(n):
                env.step(actions[k % 16])
            rates.append(n * envs / (time.perf_counter() - t))
        return float(np.median(rates))


def plot(out: pathlib.Path, data: dict[str, Any]) -> None:
    """return_vs_steps.png (when the curves ran) and throughput.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if "rllib" in data:
        plot_curve(plt, out, data)
    plot_throughput(plt, out, data)


def plot_curve(plt, out: pathlib.Path, data: dict[str, Any]) -> None:
    # An RLlib iteration that ends no episode reports no mean return (NaN): draw the points that
    # have one, joined, rather than a line broken at every gap.
    steps = np.array([r["env_steps"] for r in data["rllib"]])
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, ys in (("RLlib PPO (2 runners × 4 envs, 2 servers)", [r["return_mean"] for r in data["rllib"]]),
                      ("ferrogym train (PPO, 8 envs)", data["ferrogym_train"]["return_mean_at_rllib_steps"])):
        ys = np.array(ys, dtype=float)
        ok = np.isfinite(ys)
        ax.plot(steps[ok], ys[ok], label=label)
    ax.set_xlabel("env steps")
    ax.set_ylabel(f"mean return of the last {WINDOW} episodes")
    ax.set_title("panda-reach Task 1")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "return_vs_steps.png", dpi=120)
    plt.close(fig)


def plot_throughput(plt, out: pathlib.Path, data: dict[str, Any]) -> None:
    fig, ax = plt.subplots(figsize=(6, 4))
    t = data["throughput"]
    labels = ["1 session direct\n(no Ray)", "1 runner\n1 server", "2 runners\n1 server", "2 runners\n2 servers"]
    values = [t["direct_env_steps_per_s"], t["one_runner"]["env_steps_per_s"], t["one_server"]["env_steps_per_s"],
              t["two_servers"]["env_steps_per_s"]]
    ax.bar(labels, values)
    ax.set_ylabel("env steps/s")
    ax.set_title(f"sampling, {t['envs_per_runner']} envs per session")
    fig.tight_layout()
    fig.savefig(out / "throughput.png", dpi=120)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=200_000, help="env steps of each learner (default 200000)")
    p.add_argument("--rollout", type=int, default=256, help="steps per env per iteration (default 256)")
    p.add_argument("--sample-steps", type=int, default=8192,
                   help="env steps per runner in the throughput runs (default 8192)")
    p.add_argument("--repeats", type=int, default=3, help="timed rounds of each throughput run (default 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-episode-steps", type=int, default=500, help="episode length (default 500, Task 1's)")
    p.add_argument("--nodes", type=int, default=2, help="local Ray nodes (default 2)")
    p.add_argument("--cpus-per-node", type=int, default=1, help="CPUs of each Ray node (default 1)")
    p.add_argument("--skip-curve", action="store_true", help="only the throughput figures")
    p.add_argument("--out", default="results/rllib", help="output folder (default results/rllib)")
    args = p.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    data: dict[str, Any] = {"args": vars(args), "machine": {"cpus": os.cpu_count()}}
    with contextlib.ExitStack() as stack:
        servers = [stack.enter_context(ferrogym.LocalServer()) for _ in range(2)]
        a, b = servers[0].address, servers[1].address
        cluster = stack.enter_context(ray_cluster.LocalRayCluster(args.nodes, args.cpus_per_node))
        cluster.connect()
        envs = 4
        direct = direct_rate(a, envs, args.sample_steps, args.max_episode_steps, args.repeats)
        one_runner = sampling_rate([a], args, 1, envs)
        one = sampling_rate([a], args, 2, envs)
        two = sampling_rate([a, b], args, 2, envs)
        data["throughput"] = {
            "envs_per_runner": envs,
            "direct_env_steps_per_s": direct,
            "one_runner": one_runner, "one_server": one, "two_servers": two,
            "two_over_one_server": two["env_steps_per_s"] / one["env_steps_per_s"],
            # What a runner adds per env step over stepping its session directly.
            "runner_overhead_us_per_env_step": 1e6 * (1 / one_runner["env_steps_per_s"] - 1 / direct),
        }
        print(json.dumps(data["throughput"], indent=1), flush=True)
        if not args.skip_curve:
            data["rllib"] = rllib_curve([a, b], args)
    if not args.skip_curve:
        data["ferrogym_train"] = ferrogym_train_curve(args, out, [r["env_steps"] for r in data["rllib"]])
        data["rllib_seconds"] = sum(r["seconds"] for r in data["rllib"])
    (out / "figures.json").write_text(json.dumps(data, indent=1))
    plot(out, data)
    print(f"wrote {out / 'figures.json'}")


if __name__ == "__main__":
    main()
