"""Time to a reward level: Stable-Baselines3 PPO over the gRPC client vs `ferrogym train`.

    python clients/python/examples/sb3_vs_ferrogym_train.py --level 30000 --out runs/sb3_vs

Both learners get the same hyperparameters — `ferrogym train`'s PPO defaults (CleanRL's
ppo_continuous_action): 8 envs × 256 steps per rollout, 10 epochs of 32 minibatches (64
samples), Adam lr 3e-4 annealed linearly to 0 over 2e5 steps, γ 0.99, λ 0.95, clip 0.2 (policy
and value), no entropy bonus, value coefficient 0.5, gradient-norm clip 0.5, 64×64 tanh actor and
critic with orthogonal init, log σ initialised at 0, observations and rewards normalised (SB3's
VecNormalize) — and one libtorch thread each. Each stops at the first rollout whose mean return
over the last 20 episodes reaches --level (or at --timesteps). Prints one JSON line per learner
with the wall time and env steps to the level; writes OUT/comparison.json.
"""
import argparse
import contextlib
import json
import pathlib
import subprocess
import time

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

import ferrogym
from ferrogym.sb3 import FerroGymVecEnv


class Level(BaseCallback):
    """Stops training once the mean of the last 20 episode returns reaches `level`."""

    def __init__(self, level):
        super().__init__()
        self.level, self.returns, self.reached = level, [], None
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "episode" in info:
                self.returns.append(float(info["episode"]["r"]))
        return True

    def _on_rollout_end(self) -> None:
        last = self.returns[-20:]
        if self.reached is None and last and sum(last) / len(last) >= self.level:
            self.reached = (int(self.num_timesteps), time.perf_counter() - self.t0)


def run_sb3(args, address):
    torch.set_num_threads(1)
    env = FerroGymVecEnv("panda-reach", num_envs=8, address=address, task="task1", gravity_compensation=True)
    env = VecNormalize(VecMonitor(env), norm_obs=True, norm_reward=True, clip_obs=10.0, clip_reward=10.0, gamma=0.99)
    total = args.timesteps
    model = PPO(
        "MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=10,
        learning_rate=lambda progress: 3e-4 * progress, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
        clip_range_vf=0.2, ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5, normalize_advantage=True,
        policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.Tanh, log_std_init=0.0,
                           ortho_init=True),
        seed=args.seed, device="cpu", verbose=0,
    )
    cb = Level(args.level)
    t0 = time.perf_counter()

    class Stop(BaseCallback):
        """Ends learn() once the level is reached."""

        def _on_step(self):
            return cb.reached is None

    model.learn(total_timesteps=total, callback=CallbackList([cb, Stop()]), progress_bar=False)
    wall = time.perf_counter() - t0
    env.close()
    return {"learner": "sb3-ppo over gRPC", "level": args.level,
            "steps_to_level": cb.reached[0] if cb.reached else None,
            "seconds_to_level": cb.reached[1] if cb.reached else None,
            "steps": int(model.num_timesteps), "wall_s": wall, "steps_per_s": model.num_timesteps / wall,
            "final_mean_return_20": sum(cb.returns[-20:]) / max(1, len(cb.returns[-20:]))}


def run_ferrogym(args):
    out = args.out / "ferrogym"
    subprocess.run(["rm", "-rf", str(out)], check=True)
    cmd = [ferrogym.launch.find_binary(), "train", "panda-reach", "--out", str(out), "--seed", str(args.seed),
           "--total-steps", str(args.timesteps), "--target-return", str(args.level), "--quiet", "--hp", "torch_threads=1"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    wall = time.perf_counter() - t0
    s = json.loads((out / "summary.json").read_text())
    r = s.get("reached_target_at") or {}
    return {"learner": "ferrogym train (in-process)", "level": args.level, "steps_to_level": r.get("global_step"),
            "seconds_to_level": r.get("wall_s"), "steps": s["global_step"], "wall_s": wall,
            "steps_per_s": s["steps_per_s"], "final_mean_return_20": s["final_mean_return"],
            "time_split_s": s["time_split_s"]}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--level", type=float, default=30000.0)
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/sb3_vs_ferrogym"))
    p.add_argument("--skip-ferrogym", action="store_true")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    results = []
    if not args.skip_ferrogym:
        results.append(run_ferrogym(args))
        print(json.dumps(results[-1]), flush=True)
    with contextlib.ExitStack() as stack:
        address = stack.enter_context(ferrogym.LocalServer()).address
        results.append(run_sb3(args, address))
        print(json.dumps(results[-1]), flush=True)
    (args.out / "comparison.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
