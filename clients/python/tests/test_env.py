"""RemoteEnv is a proper gymnasium.Env: check_env for every registered env, registration, seeding."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ferrogym


def env_ids(address):
    with ferrogym.Client(address) as c:
        return [e.id for e in c.list_envs()]


def test_check_env_for_every_registered_env(address):
    ids = env_ids(address)
    assert {"mjcf", "panda-reach"} <= set(ids)
    for env_id in ids:
        env = ferrogym.RemoteEnv(env_id, address=address)
        try:
            check_env(env, skip_render_check=True)
        finally:
            env.close()


def test_gymnasium_make_with_config_kwargs(address):
    env = gym.make("ferrogym/PandaReach-v0", address=address, task="task2", append_goal_and_ee=True)
    obs, info = env.reset(seed=3)
    assert obs.shape == (20,)
    np.testing.assert_allclose(obs[14:17], [0.40, 0.40, 0.0], atol=1e-6)  # Table 2's Task 2 goal
    obs, r, term, trunc, info = env.step(env.action_space.sample())
    assert set(info) >= {"reward_tanh", "reward_bonus", "distance_m"}
    assert abs(info["reward_tanh"] + info["reward_bonus"] - r) < 1e-4
    env.close()
    # The module:name form imports ferrogym itself.
    env = gym.make("ferrogym:ferrogym/Mjcf-v0", address=address)
    env.close()


def test_capsule_track_v1_is_gymnasiums_capsuletrack_v1_with_its_own_defaults(address):
    assert ferrogym.gym_name("capsule-track-v1") == "ferrogym/CapsuleTrack-v1"
    assert ferrogym.gym_name("capsule-track") == "ferrogym/CapsuleTrack-v0"
    with ferrogym.Client(address) as c:
        schema = {e.id: {f.name: f.default for f in e.config} for e in c.list_envs()}
    assert (schema["capsule-track-v1"]["version"], schema["capsule-track"]["version"]) == (1, 0)
    assert schema["capsule-track-v1"]["magnet_moment_am2"] == pytest.approx(0.3)
    env = gym.make("ferrogym/CapsuleTrack-v1", address=address, stomach="glass-box")
    obs, info = env.reset(seed=1)
    assert obs.shape == (36,)
    obs, r, term, trunc, info = env.step(env.action_space.sample())
    assert info["translational_error_mm"] >= 0.0 and np.isfinite(r)
    env.close()


def test_seeding_is_deterministic(address):
    a = ferrogym.RemoteEnv("mjcf", address=address)
    b = ferrogym.RemoteEnv("mjcf", address=address)
    oa, _ = a.reset(seed=11)
    ob, _ = b.reset(seed=11)
    np.testing.assert_array_equal(oa, ob)
    for _ in range(20):
        act = np.array([0.3], dtype=np.float32)
        ra, rb = a.step(act), b.step(act)
        np.testing.assert_array_equal(ra[0], rb[0])
    oc, _ = b.reset(seed=12)
    assert not np.array_equal(oa, oc)
    a.close()
    b.close()


def test_episode_end_is_truncation_with_reason(address):
    env = ferrogym.RemoteEnv("mjcf", address=address, max_episode_steps=4)
    env.reset(seed=0)
    for t in range(4):
        _, _, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
    assert trunc and not term and info["end_reason"] == "time_limit"
    with pytest.raises(ferrogym.ServerError):
        env.step(np.zeros(1, dtype=np.float32))  # autoreset is off for a single env: reset first
    env.reset()
    env.close()


def test_domain_randomisation_is_config_and_comes_back_in_the_reset_info(address):
    table = {
        "body_mass": {"dist": "uniform", "low": 0.5, "high": 1.5},
        "obs_noise:qvel": {"dist": "normal", "mean": 0.0, "std": 0.01},
    }
    env = gym.make("ferrogym/Mjcf-v0", address=address, randomise=table)
    try:
        _, info = env.reset(seed=4)
        drawn = {k: v for k, v in info.items() if k.startswith("randomise/")}
        assert set(drawn) == {"randomise/body_mass:cart", "randomise/body_mass:pole"}
        assert all(0.5 <= v <= 1.5 for v in drawn.values())
        _, again = env.reset(seed=4)
        assert again["randomise/body_mass:pole"] == drawn["randomise/body_mass:pole"]
        _, other = env.reset(seed=5)
        assert other["randomise/body_mass:pole"] != drawn["randomise/body_mass:pole"]
        # A snapshot carries the episode's draws: restored after another episode, they return.
        _, first = env.reset(seed=4)
        snap = env.unwrapped.get_state()
        env.reset(seed=6)
        _, restored = env.unwrapped.set_state(snap)
        assert restored["randomise/body_mass:pole"] == first["randomise/body_mass:pole"]
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()
    bad = {"body_mass:wheel": {"dist": "uniform", "low": 0.5, "high": 1.5}}
    with pytest.raises(ferrogym.ServerError) as e:
        gym.make("ferrogym/Mjcf-v0", address=address, randomise=bad).reset(seed=0)
    assert "wheel" in str(e.value) and "randomise" in str(e.value)
