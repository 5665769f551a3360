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


def test_a_server_killed_mid_training_is_a_clear_error_and_the_saved_model_trains_on(tmp_path):
    """SIGKILL of the server under SB3's PPO: the next step raises ServerError UNAVAILABLE naming
    the address and `ferrogym serve` (within the RPC timeout, not a hang), and the model saved
    before it trains on against a new server — the resume README's SB3 section describes."""
    import os
    import signal
    import time

    import pytest

    import ferrogym
    from ferrogym import ServerError

    srv = ferrogym.LocalServer().start()
    client = ferrogym.Client(srv.address, timeout=30)
    env = FerroGymVecEnv("panda-reach", num_envs=2, client=client, max_episode_steps=50)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=64)
    model.save(tmp_path / "ppo")
    os.kill(srv.proc.pid, signal.SIGKILL)
    srv.proc.wait()
    t0 = time.time()
    with pytest.raises(ServerError) as e:
        model.learn(total_timesteps=64, reset_num_timesteps=False)
    assert time.time() - t0 < 60, "answered within the RPC timeout"
    assert e.value.code.name == "UNAVAILABLE" and "ferrogym serve" in str(e.value), str(e.value)
    env.close()  # the server is gone: closing is not an error
    client.close()
    with ferrogym.LocalServer() as again:
        env = FerroGymVecEnv("panda-reach", num_envs=2, address=again.address, max_episode_steps=50)
        resumed = PPO.load(tmp_path / "ppo", env=env, device="cpu")
        resumed.learn(total_timesteps=64, reset_num_timesteps=False)
        assert resumed.num_timesteps >= 128
        env.close()
