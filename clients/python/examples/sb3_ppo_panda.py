"""Train Stable-Baselines3 PPO on panda-reach over gRPC and save a learning curve.

    python clients/python/examples/sb3_ppo_panda.py --timesteps 200000 --out runs/sb3_ppo

Writes OUT/learning_curve.png (episodic reward against env steps), OUT/episodes.csv and the
trained model OUT/model.zip. Without --address a local server is started.
"""
import argparse
import contextlib
import csv
import pathlib
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor  # noqa: E402

import ferrogym  # noqa: E402
from ferrogym.sb3 import FerroGymVecEnv  # noqa: E402


class EpisodeLog(BaseCallback):
    """Collects (env steps, episodic reward, wall seconds) of each finished episode."""

    def __init__(self):
        super().__init__()
        self.rows = []
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "episode" in info:
                self.rows.append((self.num_timesteps, info["episode"]["r"], time.perf_counter() - self.t0))
        return True


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--timesteps", type=int, default=200_000)
    p.add_argument("--num-envs", type=int, default=4, help="the paper used 4 workers")
    p.add_argument("--task", default="task1")
    p.add_argument("--no-gravity-compensation", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/sb3_ppo_panda"))
    p.add_argument("--address", default=None, help="host:port of a running server")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        address = args.address or stack.enter_context(ferrogym.LocalServer()).address
        env = VecMonitor(FerroGymVecEnv("panda-reach", num_envs=args.num_envs, address=address, task=args.task,
                                        gravity_compensation=not args.no_gravity_compensation))
        model = PPO("MlpPolicy", env, n_steps=512, batch_size=256, seed=args.seed, device="cpu", verbose=0)
        log = EpisodeLog()
        model.learn(total_timesteps=args.timesteps, callback=log, progress_bar=False)
        model.save(args.out / "model.zip")
        env.close()
    with open(args.out / "episodes.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["env_steps", "episodic_reward", "wall_s"])
        w.writerows(log.rows)
    fig, ax = plt.subplots(figsize=(7, 4))
    if log.rows:
        steps, rewards, _ = zip(*log.rows)
        ax.plot(steps, rewards, ".", alpha=0.4, label="episodes")
        k = max(1, len(rewards) // 20)
        smooth = [sum(rewards[max(0, i - k):i + 1]) / len(rewards[max(0, i - k):i + 1]) for i in range(len(rewards))]
        ax.plot(steps, smooth, "-", label=f"running mean ({k + 1} episodes)")
    ax.axhline(65000, color="grey", ls=":", label="maximum (65,000)")
    ax.set_xlabel("env steps")
    ax.set_ylabel("episodic reward")
    gc = "without" if args.no_gravity_compensation else "with"
    ax.set_title(f"SB3 PPO on panda-reach {args.task}, {gc} gravity compensation")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "learning_curve.png", dpi=120)
    last = [r for _, r, _ in log.rows[-20:]]
    print(f"{len(log.rows)} episodes; mean of the last {len(last)}: {sum(last) / max(1, len(last)):.0f}; "
          f"wrote {args.out}/learning_curve.png")


if __name__ == "__main__":
    main()
