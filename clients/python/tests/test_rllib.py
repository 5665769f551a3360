"""ferrogym.rllib without a Ray cluster: the env RLlib's runners step, the creator's address
choice and failover, and the checks of `configure`, against real servers."""
import grpc
import numpy as np
import pytest

pytest.importorskip("ray.rllib")

import ferrogym  # noqa: E402
from ferrogym import rllib  # noqa: E402
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.env.env_errors import StepFailedRecreateEnvError  # noqa: E402

SHORT = {"max_episode_steps": 3}


def hint(worker_index, previous_address=None, previous_failed=False):
    return {rllib._RUNNER_KEY: {"worker_index": worker_index, "previous_address": previous_address,
                                "previous_failed": previous_failed}}


def test_spread_by_worker_index():
    assert [rllib.start_address_index(k, 2) for k in range(5)] == [0, 0, 1, 0, 1]
    assert [rllib.start_address_index(k, 3) for k in range(1, 7)] == [0, 1, 2, 0, 1, 2]
    with pytest.raises(ValueError):
        rllib.start_address_index(1, 0)


def test_server_env_id_accepts_ferrogym_names_and_refuses_others():
    assert rllib.server_env_id("ferrogym/PandaReach-v0") == "panda-reach"
    assert rllib.server_env_id("panda-reach") == "panda-reach"
    ferrogym.register("my-new-env")
    assert rllib.server_env_id("ferrogym/MyNewEnv-v0") == "my-new-env"
    with pytest.raises(ValueError, match="not a registered"):
        rllib.server_env_id("ferrogym/Nope-v0")
    with pytest.raises(ValueError, match="not a ferrogym env"):
        rllib.server_env_id("CartPole-v1")
    assert rllib.server_env_id("some-valve") == "some-valve"  # a server id: the server checks it


def test_runners_start_round_robin_and_episodes_are_keyed(server):
    other = ferrogym.LocalServer("--idle-timeout-s", "60").start()
    try:
        creator = rllib.FerrogymEnvCreator("ferrogym/PandaReach-v0", [server.address, other.address])
        envs = [creator({**SHORT, "num_envs": 2, **hint(k)}) for k in (1, 2, 3)]
        assert [e.address for e in envs] == [server.address, other.address, server.address]
        env = envs[0]
        assert env.metadata["autoreset_mode"].name == "NEXT_STEP" and env.session.autoreset == "next-step"
        env.reset(seed=0)
        keys = []
        for _ in range(7):  # episodes of 3 steps, next-step autoreset: ends at steps 3 and 7
            obs, rew, term, trunc, infos = env.step(np.zeros(env.action_space.shape, np.float32))
            done = term | trunc
            if done.any():
                assert list(infos["_ferrogym_episode"]) == list(done)
                keys += [infos["ferrogym_episode"][i] for i in np.flatnonzero(done)]
            else:
                assert "ferrogym_episode" not in infos
        assert keys == [f"{server.address}|{env.session.id}|{i}|{n}" for n in (0, 1) for i in (0, 1)]
        for e in envs:
            e.close()
    finally:
        other.stop()


def test_a_server_that_goes_away_raises_the_recreate_error_and_the_next_live_one_is_chosen():
    a, b, c = (ferrogym.LocalServer("--idle-timeout-s", "60").start() for _ in range(3))
    try:
        creator = rllib.FerrogymEnvCreator("panda-reach", [a.address, b.address, c.address])
        env = creator({**SHORT, "num_envs": 2, **hint(1)})
        assert env.address == a.address
        env.reset(seed=1)
        a.proc.kill()
        a.proc.wait()
        b.stop()
        with pytest.raises(StepFailedRecreateEnvError, match=a.address):
            env.step(np.zeros(env.action_space.shape, np.float32))
        assert env.failed
        env.close()  # nothing left to close on a dead server: no error
        # RLlib rebuilds the env: after a (dead), b is dead too, c takes it.
        rebuilt = creator({**SHORT, "num_envs": 2, **hint(1, a.address, True)})
        assert rebuilt.address == c.address
        rebuilt.reset(seed=2)
        rebuilt.step(np.zeros(rebuilt.action_space.shape, np.float32))
        # A rebuild without a failure stays where it was.
        again = creator({**SHORT, "num_envs": 1, **hint(1, c.address, False)})
        assert again.address == c.address
        c.stop()
        with pytest.raises(StepFailedRecreateEnvError):
            rebuilt.reset()
        with pytest.raises(ConnectionError, match="no ferrogym server accepts a session"):
            creator({**SHORT, "num_envs": 2, **hint(1, c.address, True)})
        rebuilt.close()
        again.close()
    finally:
        for s in (a, b, c):
            s.stop()


def test_token_and_tls_are_passed_through_and_a_wrong_token_is_not_taken_for_a_dead_server(tls_files):
    cert, key = tls_files
    with ferrogym.LocalServer("--tls-cert", str(cert), "--tls-key", str(key), token="s3cret") as srv:
        good = rllib.FerrogymEnvCreator("panda-reach", [srv.address], token="s3cret",
                                        root_certificates=cert.read_bytes())
        env = good({**SHORT, "num_envs": 2, **hint(1)})
        env.reset(seed=0)
        env.close()
        bad = rllib.FerrogymEnvCreator("panda-reach", [srv.address], token="wrong",
                                       root_certificates=cert.read_bytes())
        with pytest.raises(ferrogym.ServerError) as e:
            bad({**SHORT, "num_envs": 2, **hint(1)})
        assert e.value.code == grpc.StatusCode.UNAUTHENTICATED
    with pytest.raises(TypeError, match="PEM"):
        rllib.FerrogymEnvCreator("panda-reach", ["127.0.0.1:1"], root_certificates=str(cert))


def test_next_step_autoreset_is_enforced(server):
    with pytest.raises(ValueError, match="next-step"):
        rllib.RLlibVectorEnv("panda-reach", 2, server.address, autoreset_mode="same-step")
    with pytest.raises(ValueError, match="next-step"):
        rllib.configure(PPOConfig(), "panda-reach", [server.address], env_config={"autoreset_mode": "same-step"})
    config = rllib.configure(PPOConfig(), "panda-reach", [server.address],
                             env_config={"autoreset_mode": "next_step", "task": "task1"})
    assert config.env_config == {"task": "task1"}


@pytest.mark.skipif(not ferrogym.local.available(), reason="the extension is not built")
def test_the_local_creator_steps_in_this_process_with_keyed_episodes():
    creator = rllib.FerrogymEnvCreator("ferrogym/PandaReach-v0", "local")
    env = creator({**SHORT, "num_envs": 2, **hint(1)})
    try:
        assert isinstance(env, rllib.RLlibLocalVectorEnv) and env.address == "local"
        obs0, _ = env.reset(seed=0)
        obs1, _, term, trunc, infos = env.step(np.full(env.action_space.shape, 0.5, np.float32))
        assert obs1 is not obs0 and not np.array_equal(obs0, obs1), "fresh arrays every step (RLlib keeps them)"
        keys = []
        for _ in range(6):
            obs, rew, term, trunc, infos = env.step(np.zeros(env.action_space.shape, np.float32))
            if (term | trunc).any():
                keys += [infos["ferrogym_episode"][i] for i in np.flatnonzero(term | trunc)]
        assert keys == [f"local|{env.session_id}|{i}|{n}" for n in (0, 1) for i in (0, 1)]
        assert env.ledger()["episodes_ended"] == [2, 2]
    finally:
        env.close()
    with pytest.raises(ValueError, match="next-step"):
        creator({"num_envs": 1, "autoreset_mode": "same-step", **hint(1)})


def test_configure_sets_one_batched_session_per_runner_and_fault_tolerance(server):
    config = rllib.configure(PPOConfig(), "ferrogym/PandaReach-v0", f"{server.address},127.0.0.1:1",
                             num_env_runners=3, num_envs_per_env_runner=5, env_config={"task": "task1"})
    assert config.env.startswith("ferrogym/PandaReach-v0@rllib-")
    assert config.gym_env_vectorize_mode == "vector_entry_point"
    assert config.env_runner_cls is rllib.FerrogymEnvRunner
    assert (config.num_env_runners, config.num_envs_per_env_runner) == (3, 5)
    assert config.restart_failed_sub_environments and config.restart_failed_env_runners
    assert rllib.log_episode_keys in config.callbacks_on_episode_end
    # Another set of addresses is another registered env, not an overwrite.
    other = rllib.configure(PPOConfig(), "ferrogym/PandaReach-v0", [server.address])
    assert other.env != config.env


@pytest.mark.parametrize("kwargs, error", [
    ({"addresses": []}, "at least one"),
    ({"addresses": ["localhost"]}, "host:port"),
    ({"addresses": ["127.0.0.1:5", "127.0.0.1:5"]}, "duplicates"),
    ({"env": "ferrogym/Nope-v0"}, "not a registered"),
    ({"env_config": {"token": "x"}}, "connection setting"),
    ({"env_config": {"address": "127.0.0.1:5"}}, "connection setting"),
    ({"num_env_runners": -1}, "num_env_runners"),
    ({"num_envs_per_env_runner": 0}, "num_envs_per_env_runner"),
    ({"rpc_timeout_s": 0}, "rpc_timeout_s"),
    ({"threads": -1}, "threads"),
])
def test_configure_refuses_bad_input(kwargs, error):
    args = {"env": "ferrogym/PandaReach-v0", "addresses": ["127.0.0.1:50051"], **kwargs}
    with pytest.raises(ValueError, match=error):
        rllib.configure(PPOConfig(), args.pop("env"), args.pop("addresses"), **args)
    with pytest.raises(TypeError, match="AlgorithmConfig"):
        rllib.configure({"env": "x"}, "panda-reach", ["127.0.0.1:50051"])


def test_configure_refuses_the_old_api_stack_and_multi_agent():
    old = PPOConfig().api_stack(enable_rl_module_and_learner=False, enable_env_runner_and_connector_v2=False)
    with pytest.raises(ValueError, match="new API stack"):
        rllib.configure(old, "panda-reach", ["127.0.0.1:50051"])
    multi = PPOConfig().multi_agent(policies={"a", "b"}, policy_mapping_fn=lambda agent, episode, **kw: "a")
    with pytest.raises(ValueError, match="single-agent"):
        rllib.configure(multi, "panda-reach", ["127.0.0.1:50051"])


def test_the_creator_needs_its_runner_and_the_vector_entry_point(server):
    creator = rllib.FerrogymEnvCreator("panda-reach", [server.address])
    with pytest.raises(ValueError, match="FerrogymEnvRunner"):
        creator({"num_envs": 2})
    with pytest.raises(ValueError, match="vector_entry_point"):
        creator(hint(1))
    with pytest.raises(ValueError, match="connection setting"):
        creator({"num_envs": 2, "token": "x", **hint(1)})
    assert "s3cret" not in repr(rllib.FerrogymEnvCreator("panda-reach", [server.address], token="s3cret"))


def test_an_env_the_server_does_not_know_is_its_clear_error_not_a_failover(server):
    creator = rllib.FerrogymEnvCreator("no-such-env", [server.address])
    with pytest.raises(ferrogym.ServerError) as e:
        creator({"num_envs": 2, **hint(1)})
    assert e.value.code not in rllib.RECREATE_CODES and "no-such-env" in e.value.details
    with pytest.raises(ferrogym.ServerError) as e:
        rllib.FerrogymEnvCreator("panda-reach", [server.address])({"num_envs": 2, "tsak": "task1", **hint(1)})
    assert "tsak" in e.value.details


def wait_stopped(pid: int, timeout_s: float = 10.0) -> None:
    """Waits until every thread of process `pid` is in the stopped state (T)."""
    import os
    import time

    deadline = time.monotonic() + timeout_s
    while True:
        states = []
        for tid in os.listdir(f"/proc/{pid}/task"):
            try:
                with open(f"/proc/{pid}/task/{tid}/stat") as f:
                    states.append(f.read().rsplit(")", 1)[1].split()[0])
            except FileNotFoundError:  # the thread ended meanwhile
                pass
        if states and all(st in ("T", "t") for st in states):
            return
        if time.monotonic() > deadline:
            raise AssertionError(f"process {pid} did not stop within {timeout_s} s: thread states {states}")
        time.sleep(0.01)


def test_a_server_that_hangs_counts_as_gone_past_the_rpc_timeout():
    import signal

    hung, live = (ferrogym.LocalServer("--idle-timeout-s", "60").start() for _ in range(2))
    try:
        # The timeout bounds session creation as well: generous, so that a loaded machine does
        # not send the first env to the live server before the hang begins.
        creator = rllib.FerrogymEnvCreator("panda-reach", [hung.address, live.address], rpc_timeout_s=10.0)
        env = creator({**SHORT, "num_envs": 2, **hint(1)})
        assert env.address == hung.address, "runner 1 starts on the first address"
        env.reset(seed=0)
        hung.proc.send_signal(signal.SIGSTOP)  # alive, but answers nothing
        # kill() returns before every thread has stopped: on a loaded machine a runtime thread
        # that is still running could answer the step below. Wait until all of them are stopped.
        wait_stopped(hung.proc.pid)
        try:
            with pytest.raises(StepFailedRecreateEnvError, match="DEADLINE_EXCEEDED"):
                env.step(np.zeros(env.action_space.shape, np.float32))
            rebuilt = creator({**SHORT, "num_envs": 2, **hint(1, hung.address, env.failed)})
            assert rebuilt.address == live.address
            rebuilt.close()
        finally:
            hung.proc.send_signal(signal.SIGCONT)
        env.close()
    finally:
        hung.stop()
        live.stop()
