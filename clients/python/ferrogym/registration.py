"""Gymnasium registration: `gymnasium.make("ferrogym/PandaReach-v0", address=..., **config)` and
`gymnasium.make_vec("ferrogym/PandaReach-v0", num_envs=N, ...)`. The entry points, `make_env` and
`make_vector`, pick the backend by the address. With an `address` (or a `client`, or
$FERROGYM_ADDRESS set) they make `RemoteEnv` / `RemoteVectorEnv` (one batched server session);
without one, `LocalEnv` / `LocalVectorEnv`, the engine in this process, where the extension is
installed (else the remote client at the default address, as before). Neither opens N
processes. Pass the autoreset mode as `autoreset_mode="same-step"` (a keyword, as make_vec
requires).

`gymnasium.make("ferrogym:ferrogym/PandaReach-v0", ...)` imports this package on the fly."""
from __future__ import annotations

import os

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
            entry_point="ferrogym.registration:make_env",
            vector_entry_point="ferrogym.registration:make_vector",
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


#: Keywords only the remote backend takes: given without an address, they still mean remote
#: (for `gymnasium.make`, the single env renders in this process too).
_REMOTE_ONLY = ("token", "root_certificates", "render_mode", "render_camera", "render_width", "render_height",
                "warn_on_clip", "threads", "transport")
_REMOTE_ONLY_SINGLE = ("token", "root_certificates", "warn_on_clip", "transport")


def _remote(address, client, kwargs, remote_only) -> bool:
    from . import local

    return bool(address is not None or client is not None or os.environ.get("FERROGYM_ADDRESS")
                or any(k in kwargs for k in remote_only) or not local.available())


def make_env(env_id: str, address=None, client=None, **kwargs):
    """The env `gymnasium.make` makes: `RemoteEnv` with an address (or a client, or
    $FERROGYM_ADDRESS, or a remote-only keyword), `LocalEnv` in this process without one."""
    from . import local
    from .env import RemoteEnv

    if _remote(address, client, kwargs, _REMOTE_ONLY_SINGLE):
        return RemoteEnv(env_id, address=address, client=client, **kwargs)
    return local.LocalEnv(env_id, **kwargs)


def make_vector(env_id: str, num_envs: int = 1, address=None, client=None, **kwargs):
    """The vector env `gymnasium.make_vec` makes: remote with an address, in-process without one
    (see the module docs)."""
    from . import local
    from .vector import RemoteVectorEnv

    if _remote(address, client, kwargs, _REMOTE_ONLY):
        return RemoteVectorEnv(env_id, num_envs=num_envs, address=address, client=client, **kwargs)
    return local.LocalVectorEnv(env_id, num_envs, **kwargs)
