"""RLlib PPO (new API stack) on ferrogym/PandaReach-v0 over one or several ferrogym servers.

One machine (starts two local servers and a two-node Ray cluster on loopback):

    python clients/python/examples/rllib_ppo_panda.py --iterations 20

Several machines (one `ferrogym serve` per node, a Ray cluster across them, see the README's
"Ray RLlib: beyond one machine"):

    python clients/python/examples/rllib_ppo_panda.py --ray-address 10.0.0.1:6379 \\
        --addresses 10.0.0.1:50051,10.0.0.2:50051 --token-file token --ca-file ca.pem \\
        --runners 8 --envs-per-runner 16 --iterations 200

Prints one line per iteration (env steps, mean episode return, episodes per server) and writes
OUT/progress.csv.
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import pathlib

import ferrogym
from ferrogym import ray_cluster, rllib


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--addresses", help="ferrogym servers, host:port,host:port (default: start two local ones)")
    p.add_argument("--ray-address", help="a running Ray cluster (default: start a local one on loopback)")
    p.add_argument("--nodes", type=int, default=2, help="nodes of the local Ray cluster (default 2)")
    p.add_argument("--cpus-per-node", type=int, default=1, help="CPUs of each local Ray node (default 1)")
    p.add_argument("--runners", type=int, default=2, help="env runners, one batched session each (default 2)")
    p.add_argument("--envs-per-runner", type=int, default=4, help="envs in each runner's session (default 4)")
    p.add_argument("--iterations", type=int, default=10, help="PPO iterations (default 10)")
    p.add_argument("--batch", type=int, default=2048, help="env steps per iteration (default 2048)")
    p.add_argument("--task", default="task1", help="panda-reach task (default task1)")
    p.add_argument("--max-episode-steps", type=int, default=500, help="episode length (default 500)")
    p.add_argument("--token-file", help="file holding the servers' token")
    p.add_argument("--ca-file", help="PEM root certificate(s) of the servers (TLS)")
    p.add_argument("--out", default="runs/rllib_ppo_panda", help="output folder (default runs/rllib_ppo_panda)")
    args = p.parse_args()

    token = pathlib.Path(args.token_file).read_text().strip() if args.token_file else None
    ca = pathlib.Path(args.ca_file).read_bytes() if args.ca_file else None
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        if args.addresses:
            addresses = args.addresses.split(",")
        else:
            addresses = [stack.enter_context(ferrogym.LocalServer()).address for _ in range(2)]
        if args.ray_address:
            import ray

            ray.init(address=args.ray_address)
            stack.callback(ray.shutdown)
        else:
            cluster = stack.enter_context(ray_cluster.LocalRayCluster(args.nodes, args.cpus_per_node))
            cluster.connect()
        config = rllib.ppo_config(
            "ferrogym/PandaReach-v0", addresses, num_env_runners=args.runners,
            num_envs_per_env_runner=args.envs_per_runner, token=token, root_certificates=ca,
            env_config={"task": args.task, "max_episode_steps": args.max_episode_steps})
        fragment = max(1, args.batch // max(1, args.runners * args.envs_per_runner))
        config = (config.training(train_batch_size=args.batch, minibatch_size=min(64, args.batch), num_epochs=10)
                  .env_runners(rollout_fragment_length=fragment)
                  .learners(num_learners=0))
        algo = config.build_algo()
        stack.callback(algo.stop)
        with open(out / "progress.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["iteration", "env_steps", "episode_return_mean", "episodes"])
            for it in range(args.iterations):
                er = algo.train()["env_runners"]
                steps, ret = er["num_env_steps_sampled_lifetime"], er.get("episode_return_mean", float("nan"))
                per_server = er.get("ferrogym", {}).get("episodes_per_server", {})
                w.writerow([it, int(steps), ret, int(er.get("num_episodes_lifetime", 0))])
                f.flush()
                print(f"iteration {it}: env steps {int(steps)}, episode return mean {ret:.2f}, "
                      f"episodes per server {per_server}", flush=True)
    print(f"wrote {out / 'progress.csv'}")


if __name__ == "__main__":
    main()
