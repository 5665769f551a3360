"""RLlib PPO on a real local Ray cluster (a head and one more node, on loopback only) against
two real ferrogym servers: training, spreading, token + TLS, and a server killed mid-training."""
import math
import os
import socket
import threading
from collections import defaultdict

import pytest

pytest.importorskip("ray.rllib")

import ferrogym  # noqa: E402
from ferrogym import rllib  # noqa: E402
from ferrogym import ray_cluster  # noqa: E402
from ferrogym.ray_cluster import LocalRayCluster  # noqa: E402

EPISODE_STEPS = 20  # short episodes: several end in every iteration
RUNNERS, ENVS = 2, 4


@pytest.fixture(scope="module")
def cluster():
    """Two Ray nodes of one CPU each (one runner per node), bound to 127.0.0.1; this process is
    the driver. Torn down, every process of it, whatever the tests did."""
    c = LocalRayCluster(num_nodes=2, cpus_per_node=1, object_store_bytes=80 * 1024 * 1024,
                              env={"OMP_NUM_THREADS": "1"})
    c.start()
    sessions = {p.pid for p in c.procs}
    try:
        c.connect()
        yield c
    finally:
        c.stop()
    assert not ray_cluster._session_members(sessions), "a Ray process of the cluster outlived stop()"


def ppo(addresses, **kwargs):
    config = rllib.ppo_config("ferrogym/PandaReach-v0", addresses, num_env_runners=RUNNERS,
                              num_envs_per_env_runner=ENVS, env_config={"max_episode_steps": EPISODE_STEPS},
                              **kwargs)
    # A tiny PPO: 256 steps per iteration, one epoch, a small net; the learner runs in this process.
    return (config.training(train_batch_size=256, minibatch_size=64, num_epochs=1, lr=3e-4)
            .env_runners(rollout_fragment_length=32, sample_timeout_s=120)
            .learners(num_learners=0)
            .rl_module(model_config={"fcnet_hiddens": [32, 32]})
            .debugging(seed=0))


def runner_info(algo):
    """[(worker index, server address, env ledgers)] of the remote runners, by worker index."""
    return sorted(algo.env_runner_group.foreach_env_runner(
        lambda r: (r.worker_index, r.server_address, r.env_ledgers()), local_env_runner=False))


def _hex_addr(h: str) -> str:
    host = h.split(":")[0]
    if len(host) == 8:
        return socket.inet_ntop(socket.AF_INET, bytes.fromhex(host)[::-1])
    raw = b"".join(bytes.fromhex(host[i:i + 8])[::-1] for i in range(0, 32, 8))
    return socket.inet_ntop(socket.AF_INET6, raw)


def tcp_sockets(pids):
    """(local ip, remote ip, state) of every TCP socket the processes `pids` hold."""
    inodes = set()
    for pid in pids:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                try:
                    link = os.readlink(f"/proc/{pid}/fd/{fd}")
                except OSError:
                    continue
                if link.startswith("socket:["):
                    inodes.add(link[8:-1])
        except OSError:
            continue
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if cols[9] in inodes:
                    found.append((_hex_addr(cols[1]), _hex_addr(cols[2]), cols[3]))
    return found


def is_loopback(ip: str) -> bool:
    return ip.startswith("127.") or ip in ("::1", "::ffff:127.0.0.1") or ip.startswith("::ffff:127.")


def test_ppo_trains_over_two_servers_with_token_and_tls_on_a_loopback_cluster(cluster, tls_files):
    cert, key = tls_files
    tls = ("--tls-cert", str(cert), "--tls-key", str(key), "--idle-timeout-s", "120")
    with ferrogym.LocalServer(*tls, token="t0ken") as a, ferrogym.LocalServer(*tls, token="t0ken") as b:
        algo = ppo([a.address, b.address], token="t0ken", root_certificates=cert.read_bytes()).build_algo()
        try:
            results = [algo.train() for _ in range(3)]
            # Spread by worker index: runner 1 on the first server, runner 2 on the second.
            info = runner_info(algo)
            assert [(w, addr) for w, addr, _ in info] == [(1, a.address), (2, b.address)]
            # Ray's nodes, workers and agents bind and talk to loopback only.
            pids = ray_cluster._session_members({p.pid for p in cluster.procs}) + [os.getpid()]
            socks = tcp_sockets(pids)
            assert socks and all(is_loopback(local) for local, _, _ in socks), socks
            assert all(is_loopback(remote) or remote in ("0.0.0.0", "::") for _, remote, _ in socks), socks
        finally:
            algo.stop()
    steps = [r["env_runners"]["num_env_steps_sampled_lifetime"] for r in results]
    assert steps[0] >= 256 and steps[1] > steps[0] and steps[2] > steps[1]
    ret = results[-1]["env_runners"]["episode_return_mean"]
    print(f"PPO over 2 servers: env steps {steps}, episode return mean {ret:.2f}")
    assert math.isfinite(ret) and ret > 0  # panda-reach's reward is positive every step
    per_server = results[-1]["env_runners"]["ferrogym"]["episodes_per_server"]
    assert set(per_server) == {a.address, b.address} and all(n > 0 for n in per_server.values())
    trained = results[-1]["learners"]["default_policy"]["num_module_steps_trained"]
    assert trained > 0


@pytest.mark.skipif(not ferrogym.local.available(), reason="the extension is not built")
def test_ppo_trains_on_the_in_process_backend_in_each_runner(cluster):
    algo = ppo("local").build_algo()
    try:
        results = [algo.train() for _ in range(2)]
        info = runner_info(algo)
        # Each runner steps a LocalVectorEnv in its own process: no server, no sockets to one.
        assert [addr for _, addr, _ in info] == ["local", "local"]
        pids = {ledgers[-1]["session_id"].split("-")[0] for _, _, ledgers in info}
        assert len(pids) == 2 and str(os.getpid()) not in pids, "two runner processes, not the driver"
    finally:
        algo.stop()
    steps = [r["env_runners"]["num_env_steps_sampled_lifetime"] for r in results]
    assert steps[0] >= 256 and steps[1] > steps[0]
    assert math.isfinite(results[-1]["env_runners"]["episode_return_mean"])
    assert results[-1]["env_runners"]["ferrogym"]["episodes_per_server"]["local"] > 0
    keys = [k for r in results for k in r["env_runners"]["ferrogym"]["episodes"]]
    assert keys and all(k.startswith("local|") for k in keys)
    assert results[-1]["learners"]["default_policy"]["num_module_steps_trained"] > 0


def test_killing_a_server_mid_training_moves_its_runner_to_the_other(cluster):
    a = ferrogym.LocalServer("--idle-timeout-s", "120").start()
    b = ferrogym.LocalServer("--idle-timeout-s", "120").start()
    try:
        algo = ppo([a.address, b.address]).build_algo()
        try:
            results = [algo.train() for _ in range(2)]
            before = runner_info(algo)
            assert [addr for _, addr, _ in before] == [a.address, b.address]
            # SIGKILL b while the next iteration samples.
            killer = threading.Timer(0.2, b.proc.kill)
            killer.start()
            results.append(algo.train())
            killer.join()
            b.proc.wait()
            results += [algo.train() for _ in range(3)]
            after = runner_info(algo)
        finally:
            algo.stop()
    finally:
        a.stop()
        b.stop()
    er = [r["env_runners"] for r in results]
    steps = [e["num_env_steps_sampled_lifetime"] for e in er]
    assert all(s1 > s0 for s0, s1 in zip(steps, steps[1:])), steps
    assert er[-1]["num_env_step_failures"] >= 1  # the step failed, and RLlib rebuilt the env
    # Runner 2 now steps on a; its env on b was retired as failed.
    assert [addr for _, addr, _ in after] == [a.address, a.address]
    ledgers = {w: envs for w, _, envs in after}
    assert [e["address"] for e in ledgers[1]] == [a.address]
    assert [(e["address"], e["failed"]) for e in ledgers[2]] == [(b.address, True), (a.address, False)]
    # Episodes: the ledger keys in the metrics are exactly the episodes the envs saw end, each
    # once (the episodes in flight on b when it died never ended and are the only ones lost).
    keys = [k for e in er for k in (e.get("ferrogym", {}).get("episodes") or [])]
    assert len(keys) == len(set(keys)), "an episode was counted twice"
    expected = {f"{e['address']}|{e['session_id']}|{i}|{n}"
                for envs in ledgers.values() for e in envs
                for i, count in enumerate(e["episodes_ended"]) for n in range(count)}
    assert set(keys) == expected
    assert len(keys) == er[-1]["num_episodes_lifetime"] == sum(e["num_episodes"] for e in er)
    by_server = defaultdict(int)
    for k in keys:
        by_server[k.split("|")[0]] += 1
    assert by_server[b.address] > 0 and by_server[a.address] > by_server[b.address]
    # After the failure every new episode came from a.
    assert all(k.startswith(a.address) for k in (er[-1]["ferrogym"]["episodes"] or []))
    print(f"failover: env steps {steps}, episodes per server {dict(by_server)}, "
          f"return mean {er[-1]['episode_return_mean']:.2f}")
