"""`RemoteEnv`: one server env as a gymnasium.Env, with state snapshots (`get_state`/`set_state`)."""
from __future__ import annotations

import os
import warnings
from typing import Any, Optional, Sequence

import gymnasium as gym
import numpy as np

from . import observations
from .client import DEFAULT_ADDRESS, Client


def default_address() -> str:
    """$FERROGYM_ADDRESS, else 127.0.0.1:50051."""
    return os.environ.get("FERROGYM_ADDRESS", DEFAULT_ADDRESS)


class ClipWarning:
    """Warns once when an action leaves the action space's bounds (the server clips it to them),
    if asked to (`warn_on_clip=True` on RemoteEnv and RemoteVectorEnv)."""

    def __init__(self, enabled: bool):
        self.armed = bool(enabled)

    def check(self, actions: np.ndarray, space: gym.spaces.Box) -> None:
        if self.armed and (np.any(actions < space.low) or np.any(actions > space.high)):
            self.armed = False
            warnings.warn(f"an action outside the bounds [{space.low.min()}, {space.high.max()}] was sent; "
                          "the server clips actions to the action space's bounds (warned once)", stacklevel=3)


def info_dict(names: Sequence[str], row: np.ndarray, end_reason: str = "") -> dict[str, Any]:
    info = {n: float(v) for n, v in zip(names, row)}
    if end_reason:
        info["end_reason"] = end_reason
    return info


def single_action(action, space: gym.spaces.Box) -> np.ndarray:
    """`action` as float32 of the space's shape, or ValueError saying what was expected."""
    action = np.asarray(action, dtype=np.float32)
    if action.shape != space.shape:
        n = int(np.prod(space.shape, dtype=np.int64))
        raise ValueError(f"invalid action: expected 1 × {n} = {n} action values of shape "
                         f"{space.shape}, got an array of shape {action.shape}")
    return action


class RemoteEnv(gym.Env):
    """A single env of a ferrogym server.

    Keyword arguments other than `env_id`, `address`, `token`, `client`, `root_certificates` (PEM
    bytes: TLS, as in `Client`), `transport` (as in `Client`) and the `render_*` ones are the
    env's config fields (see `ferrogym envs`), e.g. `RemoteEnv("panda-reach", task="task2")`.
    `render_mode="rgb_array"` makes `render()` return the env's frame (uint8 [H, W, 3], rendered
    on the server; `render_camera`, `render_width`, `render_height` choose the camera and size:
    default the env's first camera at 320×240), so Gymnasium's RecordVideo wrapper works.
    Episodes end exactly as on the server (terminated and truncated kept apart); the info dict
    holds the env's named per-step scalars (reward terms, errors) and `end_reason` when it ended.
    `get_state()`/`set_state(snapshot)` save and restore the env (see `Session.get_state`); under
    `gym.make` call them on `env.unwrapped`, after a first `reset()` (Gymnasium's order-enforcing
    wrapper refuses a step before one).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, env_id: str = "panda-reach", address: Optional[str] = None, token: Optional[str] = None,
                 client: Optional[Client] = None, render_mode: Optional[str] = None, render_camera: str = "",
                 render_width: int = 320, render_height: int = 240, root_certificates: Optional[bytes] = None,
                 warn_on_clip: bool = False, transport: str = "auto", **config):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self._clip_warning = ClipWarning(warn_on_clip)
        self._own_client = client is None
        self.client = client or Client(address or default_address(), token=token,
                                       root_certificates=root_certificates, transport=transport)
        self.session = self.client.create_session(env_id, 1, config=config, autoreset="disabled")
        spec = self.session.spec
        self.env_id = env_id
        self.observation_space = spec.observation_space
        self.action_space = spec.action_space
        self.info_names = spec.info_names
        self.render_mode = render_mode
        self.render_camera, self.render_width, self.render_height = render_camera, render_width, render_height
        # Real time: one frame per control period (RecordVideo reads this for the file's rate).
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / spec.control_period_s))}
        self._first_reset = True

    def _open_session(self):
        """The session, or a clear error once the env is closed."""
        if getattr(self, "session", None) is None:
            raise RuntimeError("this RemoteEnv is closed; make a new one to step again")
        return self.session

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is None and self._first_reset:
            # As Gymnasium: a first reset without a seed starts from a random seed (drawn from
            # the freshly, randomly seeded np_random); later unseeded resets continue the stream.
            seed = int(self.np_random.integers(0, 2**63 - 1))
        self._first_reset = False
        r = self._open_session().reset(seed=seed)
        return observations.row(r.observations(self.session.spec), 0), info_dict(self.info_names, r.info[0])

    def step(self, action):
        action = single_action(action, self.action_space)
        self._clip_warning.check(action, self.action_space)
        action = action.reshape((1,) + self.action_space.shape)
        r = self._open_session().step(action)
        return (
            observations.row(r.observations(self.session.spec), 0),
            float(r.reward[0]),
            bool(r.terminated[0]),
            bool(r.truncated[0]),
            info_dict(self.info_names, r.info[0], r.end_reasons[0]),
        )

    def render(self):
        """The env's current frame, uint8 [H, W, 3] (render_mode "rgb_array"); None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        return self._open_session().render(camera=self.render_camera, width=self.render_width,
                                   height=self.render_height)[0]

    def get_state(self) -> bytes:
        """A snapshot of this env: opaque bytes that `set_state` restores into this or any other
        `RemoteEnv` of the same env id and config (also on another server)."""
        return self._open_session().get_state()[0]

    def set_state(self, snapshot: bytes):
        """Restores the env from `snapshot` and returns `(obs, info)` as they were when it was
        taken (info with `end_reason` when the saved episode had ended). The next `step` continues
        the saved run bit for bit; a snapshot taken at an episode's end needs a `reset` first, as
        the saved env did, and an unseeded `reset` continues the saved random stream.

        A bad snapshot (truncated, corrupted, of another env id or config) raises `ServerError`
        with code INVALID_ARGUMENT and leaves the env as it was.
        """
        r = self._open_session().set_state([snapshot])
        # The snapshot holds the env's random stream position: a later unseeded reset continues
        # it rather than drawing a fresh seed as a first reset does.
        self._first_reset = False
        return observations.row(r.observations(self.session.spec), 0), info_dict(self.info_names, r.info[0], r.end_reasons[0])

    def close(self):
        if getattr(self, "session", None) is not None:
            self.session.close()
            self.session = None
        if self._own_client and getattr(self, "client", None) is not None:
            self.client.close()
            self.client = None
        super().close()
