"""ferrogym: Gymnasium environments served by a ferrogym simulation server over gRPC.

    import gymnasium as gym
    import ferrogym  # registers ferrogym/PandaReach-v0, ferrogym/Mjcf-v0, ...

    env = gym.make("ferrogym/PandaReach-v0", address="127.0.0.1:50051", task="task1")
    venv = gym.make_vec("ferrogym/PandaReach-v0", num_envs=16, address="127.0.0.1:50051")
"""
from .client import Client, ServerError, Session
from .records import ConfigField, EnvInfo, Limits, ObservationField, ServerInfo, Spec, StepResult
from .env import RemoteEnv
from .launch import LocalServer
from .registration import gym_name, register, register_all, register_server_envs
from .vector import RemoteVectorEnv
from .local import LocalEnv, LocalVectorEnv, make_vec

__all__ = [
    "Client", "ServerError", "Session",
    "ConfigField", "EnvInfo", "Limits", "ObservationField", "ServerInfo", "Spec", "StepResult",
    "RemoteEnv", "RemoteVectorEnv", "LocalServer", "LocalEnv", "LocalVectorEnv", "make_vec",
    "gym_name", "register", "register_all", "register_server_envs",
]
__version__ = "0.1.0"

register_all()
