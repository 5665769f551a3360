"""Pixel observations through the Python client: image and Dict spaces that Gymnasium's checker
accepts, same-step finals with images, and Stable-Baselines3's CnnPolicy training from pixels."""
import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env
from stable_baselines3 import PPO

import ferrogym
from ferrogym.sb3 import FerroGymVecEnv


def test_pixel_and_dict_observations_are_gymnasium_spaces(address):
    env = gym.make("ferrogym/Mjcf-v0", address=address, obs_mode="pixels",
                   pixels={"width": 48, "height": 40, "frame_stack": 2})
    try:
        assert env.observation_space == gym.spaces.Box(0, 255, (40, 48, 6), np.uint8)
        obs, _ = env.reset(seed=0)
        assert obs.dtype == np.uint8 and obs.shape == (40, 48, 6)
        np.testing.assert_array_equal(obs[..., :3], obs[..., 3:], "at reset both stacked frames are the first")
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()
    env = gym.make("ferrogym/Mjcf-v0", address=address, obs_mode="state+pixels")
    try:
        assert set(env.observation_space.spaces) == {"state", "pixels"}
        obs, _ = env.reset(seed=1)
        assert obs["state"].shape == (4,) and obs["pixels"].shape == (84, 84, 3)
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_same_step_finals_carry_their_images(address):
    with ferrogym.RemoteVectorEnv("mjcf", num_envs=3, address=address, autoreset_mode="same-step",
                                  obs_mode="state+pixels", pixels={"width": 32, "height": 32},
                                  max_episode_steps=3) as v:
        v.reset(seed=0)
        for _ in range(3):
            obs, _, _, truncated, infos = v.step(np.ones((3, 1), np.float32))
        assert truncated.all() and infos["_final_obs"].all()
        last = infos["final_obs"][0]
        assert last["pixels"].shape == (32, 32, 3) and last["state"].shape == (4,)
        # The row's observation starts the next episode; the final one ended the last.
        assert not np.array_equal(last["state"], obs["state"][0])


def test_sb3_cnn_policy_learns_from_pixels(address):
    # The task needs no vision (push the cart right: reward = its x velocity), so this checks the
    # image path end to end — server rendering, the uint8 Box, SB3's CnnPolicy training on it —
    # not visual skill.
    venv = FerroGymVecEnv("mjcf", num_envs=4, address=address, obs_mode="pixels",
                          pixels={"width": 64, "height": 64}, forward_body="cart", max_episode_steps=50)
    try:
        model = PPO("CnnPolicy", venv, n_steps=64, batch_size=64, n_epochs=4, learning_rate=1e-3, seed=0)
        model.learn(4096)

        def mean_reward(act):
            obs = venv.reset()
            total = 0.0
            for _ in range(100):
                obs, r, _, _ = venv.step(act(obs))
                total += float(r.mean())
            return total / 100

        rng = np.random.default_rng(0)
        trained = mean_reward(lambda o: model.predict(o, deterministic=True)[0])
        random = mean_reward(lambda o: rng.uniform(-1, 1, (4, 1)).astype(np.float32))
        assert trained > 0.5 and trained > random + 0.3, (trained, random)
    finally:
        venv.close()


def test_pixel_envs_are_charged_to_the_session_memory_budget():
    import grpc
    import pytest

    # A pixel env charges its renderer (16 MiB) beside its model and mjData: 8 fit in 200 MiB,
    # 20 do not, and the refusal says why.
    with ferrogym.LocalServer("--max-session-memory-bytes", str(200 << 20)) as s:
        with ferrogym.RemoteVectorEnv("mjcf", num_envs=8, address=s.address, obs_mode="pixels") as v:
            v.reset(seed=0)
        with pytest.raises(ferrogym.ServerError) as e:
            ferrogym.RemoteVectorEnv("mjcf", num_envs=20, address=s.address, obs_mode="pixels")
        assert e.value.code == grpc.StatusCode.RESOURCE_EXHAUSTED
        assert "renderer" in e.value.details
