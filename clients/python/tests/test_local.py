"""The in-process backend (`ferrogym.make_vec`, the `ferrogym._native` extension): the same
trajectories as the server for the same seed and actions, arrays handed out without a copy, the
GIL released while the engine steps, clear exceptions for bad input."""
import threading

import numpy as np
import pytest

import ferrogym

pytestmark = pytest.mark.skipif(not ferrogym.local.available(), reason="the extension is not built")


def actions_for(t, n, a):
    return np.sin(0.37 * (t + np.arange(n * a, dtype=np.float32))).reshape(n, a).astype(np.float32)


@pytest.mark.parametrize("env_id,config", [("mjcf", {}), ("panda-reach", {"task": "task1"}),
                                           ("mjcf", {"randomise": {"body_mass": {"dist": "uniform", "low": 0.5, "high": 1.5}}})])
def test_local_and_remote_trajectories_are_bit_identical(address, env_id, config):
    n = 3
    local = ferrogym.make_vec(env_id, num_envs=n, autoreset_mode="same-step", max_episode_steps=20, **config)
    remote = ferrogym.RemoteVectorEnv(env_id, num_envs=n, address=address, autoreset_mode="same-step",
                                      max_episode_steps=20, **config)
    try:
        assert local.single_observation_space == remote.single_observation_space
        assert local.info_names == remote.info_names
        lo, li = local.reset(seed=[5, 6, 7])
        ro, ri = remote.reset(seed=[5, 6, 7])
        np.testing.assert_array_equal(lo, ro)
        a = local.single_action_space.shape[0]
        for t in range(25):  # past an episode end: finals and autoreset too
            act = actions_for(t, n, a)
            lo, lr, lte, ltr, linfo = local.step(act)
            ro, rr, rte, rtr, rinfo = remote.step(act)
            np.testing.assert_array_equal(lo, ro)
            np.testing.assert_array_equal(lr, rr)
            np.testing.assert_array_equal(ltr, rtr)
            for name in local.info_names:
                np.testing.assert_array_equal(linfo[name], rinfo[name])
            if "final_obs" in rinfo:
                for i in np.flatnonzero(rinfo["_final_obs"]):
                    np.testing.assert_array_equal(linfo["final_obs"][i], rinfo["final_obs"][i])
        # A snapshot of one backend restores into the other.
        snaps = local.get_state()
        ro, _ = remote.set_state(snaps)
        np.testing.assert_array_equal(ro, lo)
    finally:
        local.close()
        remote.close()


def test_arrays_are_handed_out_without_a_copy_and_copy_true_gives_fresh_ones():
    v = ferrogym.make_vec("mjcf", num_envs=4, seed=0)
    obs, _ = v.reset()
    address = obs.__array_interface__["data"][0]
    kept = obs.copy()
    obs2, reward, *_ = v.step(np.ones((4, 1), np.float32))
    assert obs2 is obs and obs2.__array_interface__["data"][0] == address, "the same buffer every call"
    assert not np.array_equal(obs, kept), "…overwritten by the step, as documented"
    v.close()
    c = ferrogym.make_vec("mjcf", num_envs=4, seed=0, copy=True)
    a, _ = c.reset()
    b, *_ = c.step(np.ones((4, 1), np.float32))
    assert a is not b and not np.shares_memory(a, b)
    c.close()


def test_a_python_thread_runs_while_the_engine_steps():
    # One long call (64 envs × 20 000 physics steps): were the GIL held through it, the counting
    # thread could not advance until it returned.
    v = ferrogym.make_vec("mjcf", num_envs=64, num_threads=1, seed=0, frame_skip=10000)
    v.reset()
    count = [0]
    stop = threading.Event()
    started = threading.Event()

    def counter():
        started.set()
        while not stop.is_set():
            count[0] += 1

    t = threading.Thread(target=counter)
    t.start()
    started.wait()
    inside = []
    original = v._batch.step

    def step_and_watch(actions):
        before = count[0]
        rows = original(actions)
        inside.append(count[0] - before)
        return rows

    v._batch = type("Watched", (), {"__getattr__": lambda s, k: getattr(original.__self__, k),
                                    "step": staticmethod(step_and_watch)})()
    v.step(np.zeros((64, 1), np.float32))
    stop.set()
    t.join()
    v.close()
    assert inside[0] > 1000, f"the other thread counted {inside[0]} times during the step"


def test_bad_input_raises_python_exceptions_and_nothing_breaks():
    with pytest.raises(ValueError, match="unknown env"):
        ferrogym.make_vec("no-such-env")
    with pytest.raises(ValueError, match="unknown field"):
        ferrogym.make_vec("mjcf", frame_skipp=3)
    v = ferrogym.make_vec("mjcf", num_envs=2, seed=0)
    v.reset()
    with pytest.raises(ValueError, match="shape"):
        v.step(np.zeros((3, 1), np.float32))
    with pytest.raises(ValueError, match="finite"):
        v.step(np.array([[np.nan], [0.0]], np.float32))
    with pytest.raises((TypeError, ValueError)):
        v.step(np.array([["left"], ["right"]]))  # not numbers
    with pytest.raises(TypeError):
        v._batch.step(np.zeros((2, 1), np.float64))  # the extension itself takes float32 only
    with pytest.raises(TypeError):
        v._batch.step(np.zeros(2, np.float32))  # …of two dimensions
    obs, *_ = v.step(np.zeros((2, 1), np.float32))  # still steps
    kept = obs.copy()
    v.close()
    with pytest.raises(RuntimeError, match="closed"):
        v.step(np.zeros((2, 1), np.float32))
    with pytest.raises(RuntimeError, match="closed"):
        v.get_state()
    # The arrays handed out are ordinary numpy arrays: after close they hold the last results.
    np.testing.assert_array_equal(obs, kept)


def test_send_and_recv_in_envpools_style():
    v = ferrogym.make_vec("mjcf", num_envs=4, seed=1)
    v.reset()
    v.send(np.zeros((4, 1), np.float32), [0, 1, 2, 3])
    got = []
    for _ in range(2):
        obs, reward, _, _, infos = v.recv(batch_size=2)
        assert obs.shape == (2, 4)
        got += list(infos["env_id"])
    assert sorted(got) == [0, 1, 2, 3]
    with pytest.raises(ValueError):
        v.recv(batch_size=1)  # nothing in flight
    v.close()


def test_sb3_trains_on_the_local_backend_and_sees_its_terminal_observations():
    from stable_baselines3 import PPO

    from ferrogym.sb3 import FerroGymVecEnv

    venv = FerroGymVecEnv("mjcf", num_envs=4, local=True, forward_body="cart", max_episode_steps=16)
    try:
        obs = venv.reset()
        for _ in range(16):
            obs, rewards, dones, infos = venv.step(np.ones((4, 1), np.float32))
        assert dones.all() and all("terminal_observation" in i for i in infos)
        assert not np.array_equal(infos[0]["terminal_observation"], obs[0]), "the new episode's first differs"
        PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0).learn(512)
    finally:
        venv.close()


def test_local_frames_are_the_servers_frames(address):
    local = ferrogym.make_vec("mjcf", num_envs=2, seed=4)
    remote = ferrogym.RemoteVectorEnv("mjcf", num_envs=2, address=address, render_mode="rgb_array",
                                      render_camera="free", render_width=64, render_height=48)
    try:
        local.reset()
        remote.reset(seed=4)
        for t in range(3):
            a = actions_for(t, 2, 1)
            local.step(a)
            remote.step(a)
        frames = local.render(camera="free", width=64, height=48)
        assert frames.shape == (2, 48, 64, 3) and frames.dtype == np.uint8
        np.testing.assert_array_equal(frames, remote.render())
        with pytest.raises(ValueError, match="unknown camera"):
            local.render(camera="nope")
    finally:
        local.close()
        remote.close()


def test_gymnasium_make_vec_picks_the_backend_by_the_address(address, monkeypatch):
    import gymnasium as gym

    monkeypatch.delenv("FERROGYM_ADDRESS", raising=False)
    v = gym.make_vec("ferrogym/Mjcf-v0", num_envs=2, frame_skip=4)
    assert isinstance(v, ferrogym.LocalVectorEnv) and v.num_envs == 2
    v.close()
    v = gym.make_vec("ferrogym/Mjcf-v0", num_envs=2, address=address, frame_skip=4)
    assert isinstance(v, ferrogym.RemoteVectorEnv)
    v.close()


@pytest.mark.parametrize("backend", ["local", "remote"])
def test_gymnasium_and_sb3_checkers_pass_on_both_backends(address, backend, monkeypatch):
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    import gymnasium as gym

    monkeypatch.delenv("FERROGYM_ADDRESS", raising=False)
    kwargs = {} if backend == "local" else {"address": address}
    for name, config in [("ferrogym/PandaReach-v0", {"task": "task1"}), ("ferrogym/Mjcf-v0", {}),
                         ("ferrogym/CapsuleTrack-v1", {})]:
        env = gym.make(name, render_mode="rgb_array", render_width=64, render_height=48, **kwargs, **config)
        try:
            assert isinstance(env.unwrapped, ferrogym.LocalEnv if backend == "local" else ferrogym.RemoteEnv)
            gym_check_env(env.unwrapped)  # render included: rgb_array frames of the right shape
            sb3_check_env(env.unwrapped, warn=True)
            env.reset(seed=0)
            assert env.render().shape == (48, 64, 3)
        finally:
            env.close()


def test_the_local_single_env_matches_the_remote_one(address):
    local = ferrogym.LocalEnv("panda-reach", task="task1", max_episode_steps=5)
    remote = ferrogym.RemoteEnv("panda-reach", address=address, task="task1", max_episode_steps=5)
    try:
        lo, li = local.reset(seed=11)
        ro, ri = remote.reset(seed=11)
        np.testing.assert_array_equal(lo, ro)
        assert li == ri
        for t in range(5):
            act = actions_for(t, 1, 7)[0]
            lstep, rstep = local.step(act), remote.step(act)
            np.testing.assert_array_equal(lstep[0], rstep[0])
            assert lstep[1:] == rstep[1:], "reward, flags and info alike"
        assert lstep[3] and lstep[4]["end_reason"] == "time_limit"
        with pytest.raises(RuntimeError, match="reset"):
            local.step(act)  # no autoreset for a single env
        kept = lstep[0]
        local.reset(seed=12)
        assert np.array_equal(kept, lstep[0]), "what the env handed out stays as it was"
    finally:
        local.close()
        remote.close()
