"""Stable-Baselines3 against the server: the VecEnv adapter and a short PPO run."""
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

from ferrogym.sb3 import FerroGymVecEnv


def test_terminal_observations_as_sb3_expects(address):
    env = FerroGymVecEnv("mjcf", num_envs=2, address=address, max_episode_steps=3)
    env.seed(3)
    obs = env.reset()
    assert obs.shape == (2, 4)
    for t in range(3):
        obs, rew, dones, infos = env.step(np.zeros((2, 1), dtype=np.float32))
    assert dones.all()
    for info in infos:
        assert info["terminal_observation"].shape == (4,)
        assert info["TimeLimit.truncated"] is True
        assert not np.array_equal(info["terminal_observation"], obs[0])
    env.close()


def test_ppo_learns_for_2000_steps_without_error(address):
    env = VecMonitor(FerroGymVecEnv("panda-reach", num_envs=4, address=address, max_episode_steps=50))
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=128, n_epochs=2, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=2000)
    assert model.num_timesteps >= 2000
    env.close()
