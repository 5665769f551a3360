"""RemoteVectorEnv: one session, Gymnasium's autoreset modes, partial reset, seeding."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import ferrogym


def venv(address, mode, n=2, **config):
    return ferrogym.RemoteVectorEnv("mjcf", num_envs=n, address=address, autoreset_mode=mode,
                                    max_episode_steps=3, **config)


def test_make_vec_uses_one_batched_session(address, client):
    before = client.server_info().sessions
    v = gym.make_vec("ferrogym/PandaReach-v0", num_envs=8, address=address)
    assert isinstance(v, ferrogym.RemoteVectorEnv)
    assert client.server_info().sessions == before + 1
    obs, infos = v.reset(seed=0)
    assert obs.shape == (8, 14) and v.observation_space.shape == (8, 14)
    assert v.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    v.close()
    assert client.server_info().sessions == before


def test_next_step_autoreset(address):
    with venv(address, "next-step") as v:
        obs0, _ = v.reset(seed=4)
        for _ in range(3):
            obs, rew, term, trunc, infos = v.step(np.full((2, 1), 0.5))
        assert trunc.all() and not term.any()
        assert (infos["end_reason"] == "time_limit").all()
        obs, rew, term, trunc, infos = v.step(np.full((2, 1), 0.5))  # consumed by the reset
        assert (rew == 0).all() and not (term | trunc).any()
        # the reset continued each env's stream: not the seeded first observation
        assert not np.array_equal(obs, obs0)


def test_same_step_autoreset_gives_final_obs(address):
    with venv(address, "same-step") as v, venv(address, "next-step") as ref:
        assert v.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        v.reset(seed=4)
        ref.reset(seed=4)
        for _ in range(3):
            obs, rew, term, trunc, infos = v.step(np.full((2, 1), 0.5))
            robs = ref.step(np.full((2, 1), 0.5))[0]
        assert trunc.all() and infos["_final_obs"].all()
        np.testing.assert_array_equal(np.stack(infos["final_obs"]), robs)
        reset_obs = ref.step(np.zeros((2, 1)))[0]
        np.testing.assert_array_equal(obs, reset_obs)
        assert set(infos["final_info"][0]) >= {"reward_forward", "reward_ctrl"}


def test_disabled_autoreset_and_partial_reset(address):
    with venv(address, "disabled", n=3) as v:
        assert v.metadata["autoreset_mode"] == AutoresetMode.DISABLED
        obs0, _ = v.reset(seed=7)
        for _ in range(3):
            obs, _, _, trunc, _ = v.step(np.zeros((3, 1)))
        assert trunc.all()
        with pytest.raises(ferrogym.ServerError):
            v.step(np.zeros((3, 1)))
        mask = np.array([True, False, True])
        obs2, infos = v.reset(seed=7, options={"reset_mask": mask})
        np.testing.assert_array_equal(obs2[mask], obs0[mask])  # reseeded: same first obs
        np.testing.assert_array_equal(obs2[1], obs[1])  # untouched env keeps its obs
        assert list(infos["_reward_forward"]) == [True, False, True]
        v.reset(options={"reset_mask": np.array([False, True, False])})
        v.step(np.zeros((3, 1)))


def test_seeding_follows_gymnasium(address):
    with venv(address, "next-step", n=3) as a, venv(address, "next-step", n=1) as b:
        oa, _ = a.reset(seed=10)
        ob, _ = b.reset(seed=12)
        np.testing.assert_array_equal(oa[2], ob[0])  # env i gets seed + i
        oc, _ = a.reset(seed=[12, 12, 5])
        np.testing.assert_array_equal(oc[0], ob[0])
        np.testing.assert_array_equal(oc[1], ob[0])


def test_wrongly_shaped_actions_are_refused_not_reshaped(address):
    """A (7, 4) or flat (28,) array for 4 envs of 7-dim actions would scramble the envs' actions
    if reshaped: it is a ValueError in the server's words, and the session steps on after it."""
    v = gym.make_vec("ferrogym/PandaReach-v0", num_envs=4, address=address)
    try:
        v.reset(seed=0)
        for bad in [np.zeros((7, 4)), np.zeros(28), np.zeros((4, 7, 1)), np.zeros((1, 7))]:
            with pytest.raises(ValueError, match=r"invalid action: expected 4 × 7 = 28 action values of shape \(4, 7\)"):
                v.step(bad)
        obs, *_ = v.step(np.zeros((4, 7)))
        assert obs.shape == (4, 14)
    finally:
        v.close()
    env = gym.make("ferrogym/PandaReach-v0", address=address)
    try:
        env.reset(seed=0)
        for bad in [np.zeros((1, 7)), np.zeros((7, 1)), np.zeros(8)]:
            with pytest.raises(ValueError, match=r"expected 1 × 7 = 7 action values of shape \(7,\)"):
                env.step(bad)
        env.step(np.zeros(7))
    finally:
        env.close()


def test_warn_on_clip_warns_once_for_actions_past_the_bounds(address):
    import warnings

    with ferrogym.RemoteVectorEnv("panda-reach", num_envs=2, address=address, warn_on_clip=True) as v:
        v.reset(seed=0)
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            v.step(np.zeros((2, 7)))
            assert not seen, "inside the bounds: no warning"
            v.step(np.full((2, 7), 5.0))
            v.step(np.full((2, 7), 5.0))
        assert len(seen) == 1 and "clips actions" in str(seen[0].message)
    with ferrogym.RemoteVectorEnv("panda-reach", num_envs=2, address=address) as v, warnings.catch_warnings():
        warnings.simplefilter("error")  # off by default: SB3's Gaussian actions leave the bounds all the time
        v.reset(seed=0)
        v.step(np.full((2, 7), 5.0))
