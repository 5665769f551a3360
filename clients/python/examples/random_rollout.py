"""Random actions on a ferrogym env through Gymnasium's vector API.

    python clients/python/examples/random_rollout.py --env panda-reach --num-envs 8 --steps 1000

Without --address a local server is started (the repository's build of `ferrogym serve`).
"""
import argparse
import contextlib
import time

import gymnasium as gym
import numpy as np

import ferrogym


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="panda-reach", help="server env id (see `ferrogym envs`)")
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--address", default=None, help="host:port of a running server")
    args = p.parse_args()
    with contextlib.ExitStack() as stack:
        address = args.address or stack.enter_context(ferrogym.LocalServer()).address
        envs = stack.enter_context(gym.make_vec(ferrogym.gym_name(args.env), num_envs=args.num_envs, address=address))
        envs.action_space.seed(args.seed)
        obs, _ = envs.reset(seed=args.seed)
        returns, running = [], np.zeros(args.num_envs)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
            running += rew
            for i in np.flatnonzero(term | trunc):
                returns.append(running[i])
                running[i] = 0.0
        dt = time.perf_counter() - t0
        print(f"{args.env}: {args.steps * args.num_envs / dt:.0f} env steps/s over {args.num_envs} envs; "
              f"{len(returns)} episodes, mean return {np.mean(returns) if returns else float('nan'):.1f}")


if __name__ == "__main__":
    main()
