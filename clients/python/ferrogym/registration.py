"""Gymnasium registration: `gymnasium.make("ferrogym/PandaReach-v0", address=..., **config)` and
`gymnasium.make_vec("ferrogym/PandaReach-v0", num_envs=N, ...)`: its vector entry point is
`RemoteVectorEnv`, so make_vec opens one batched server session, not N processes. Pass the
autoreset mode as `autoreset_mode="same-step"` (a keyword, as make_vec requires).

`gymnasium.make("ferrogym:ferrogym/PandaReach-v0", ...)` imports this package on the fly."""
from __future__ import annotations

import gymnasium as gym

#: Gymnasium names of the server's env ids.
ENV_NAMES = {
    "panda-reach": "ferrogym/PandaReach-v0",
    "mjcf": "ferrogym/Mjcf-v0",
    "capsule-track": "ferrogym/CapsuleTrack-v0",
    "capsule-track-v1": "ferrogym/CapsuleTrack-v1",
    "servicer-sync": "ferrogym/ServicerSync-v0",
}


def gym_name(env_id: str) -> str:
    """The Gymnasium name of a server env id (CamelCase of the id, namespace ferrogym; an id
    ending in -vN keeps its version, others are -v0)."""
    if env_id in ENV_NAMES:
        return ENV_NAMES[env_id]
    stem, dash, version = env_id.rpartition("-")
    if dash and version[:1] == "v" and version[1:].isdigit():
        return "ferrogym/" + "".join(p.capitalize() for p in stem.split("-")) + "-" + version
    return "ferrogym/" + "".join(p.capitalize() for p in env_id.split("-")) + "-v0"


def register(env_id: str) -> str:
    """Registers one server env id with Gymnasium (idempotent); returns its name."""
    name = gym_name(env_id)
    if name not in gym.registry:
        gym.register(
            id=name,
            entry_point="ferrogym.env:RemoteEnv",
            vector_entry_point="ferrogym.vector:RemoteVectorEnv",
            kwargs={"env_id": env_id},
            disable_env_checker=True,
        )
    return name


def register_all() -> list[str]:
    """Registers every env id ferrogym knows of."""
    return [register(e) for e in ENV_NAMES]


def register_server_envs(client) -> list[str]:
    """Registers whatever a running server lists (for envs added after this client was written)."""
    return [register(e.id) for e in client.list_envs()]
