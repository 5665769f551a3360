"""`RemoteVectorEnv`: one server session of N envs as a gymnasium.vector.VectorEnv, with state
snapshots (`get_state`/`set_state`)."""
from __future__ import annotations

from typing import Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import observations, tensors
from .client import Client
from .env import ClipWarning, default_address

_MODES = {
    "next-step": AutoresetMode.NEXT_STEP,
    "same-step": AutoresetMode.SAME_STEP,
    "disabled": AutoresetMode.DISABLED,
}


def _mode_name(mode) -> str:
    if isinstance(mode, AutoresetMode):
        return {v: k for k, v in _MODES.items()}[mode]
    name = str(mode).lower().replace("_", "-")
    if name not in _MODES:
        raise ValueError(f"autoreset_mode must be one of {sorted(_MODES)}, got {mode!r}")
    return name


def checked_actions(actions, shape: tuple, rows: int) -> np.ndarray:
    """`actions` as float32 of exactly `shape` ([rows, *action_shape]); any other shape is a
    ValueError in the server's words, never a silent reshape (a (7, 4) or flat (28,) array for 4
    envs of 7-dim actions would scramble the envs' actions). Values are sent as they are: the
    server refuses NaN/Inf and clips to the action bounds."""
    a = np.asarray(actions, dtype=np.float32)
    if a.shape != tuple(shape):
        per = int(np.prod(shape[1:], dtype=np.int64)) if len(shape) > 1 else 1
        raise ValueError(f"invalid action: expected {rows} × {per} = {rows * per} action values of shape "
                         f"{tuple(shape)}, got an array of shape {a.shape}")
    return a


class RemoteVectorEnv(gym.vector.VectorEnv):
    """N envs stepped in one batched server session.

    Autoreset follows Gymnasium 1.x and is declared in `metadata["autoreset_mode"]`: next-step
    (default), same-step (`infos["final_obs"]`/`infos["final_info"]` with their masks) or
    disabled (reset finished envs with `reset(options={"reset_mask": mask})`). Seeding: an int
    seed gives env i the seed `seed + i`; a list gives env i exactly `seed[i]` (one server call).
    `token`, `root_certificates` (PEM bytes: TLS) and `transport` ("auto", "native" or
    "grpcio") are as in `Client`, when no `client` is given. Other keyword arguments are the env's config fields. `get_state(env_ids)` and
    `set_state(snapshots, env_ids)` save and restore envs (see `Session.get_state`).
    With `render_mode="rgb_array"`, `render()` returns every env's frame in one server call,
    uint8 [num_envs, H, W, 3] (`render_camera`, `render_width`, `render_height` as in RemoteEnv).
    """

    def __init__(self, env_id: str = "panda-reach", num_envs: int = 1, address: Optional[str] = None,
                 token: Optional[str] = None, client: Optional[Client] = None,
                 autoreset_mode: Union[str, AutoresetMode] = "next-step", threads: int = 0,
                 render_mode: Optional[str] = None, render_camera: str = "", render_width: int = 320,
                 render_height: int = 240, root_certificates: Optional[bytes] = None, warn_on_clip: bool = False,
                 transport: str = "auto",
                 **config):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        # The server clips actions to the bounds without a word; with warn_on_clip the first
        # action outside them warns (once per env object).
        self._clip_warning = ClipWarning(warn_on_clip)
        mode = _mode_name(autoreset_mode)
        self._own_client = client is None
        self.client = client or Client(address or default_address(), token=token,
                                       root_certificates=root_certificates, transport=transport)
        self.session = self.client.create_session(env_id, num_envs, config=config, autoreset=mode, threads=threads)
        spec = self.session.spec
        self.env_id = env_id
        self.num_envs = num_envs
        self.single_observation_space = spec.observation_space
        self.single_action_space = spec.action_space
        self.observation_space = batch_space(spec.observation_space, num_envs)
        self.action_space = batch_space(spec.action_space, num_envs)
        self.metadata = {"autoreset_mode": _MODES[mode], "render_modes": ["rgb_array"],
                         "render_fps": max(1, round(1.0 / spec.control_period_s))}
        self.render_mode = render_mode
        self.render_camera, self.render_width, self.render_height = render_camera, render_width, render_height
        self.info_names = spec.info_names
        self._spec = spec
        self._obs = observations.zeros(spec.observation_space, num_envs)
        self._all = np.ones(num_envs, dtype=bool)

    def _infos(self, info: np.ndarray, mask: np.ndarray) -> dict:
        infos = {}
        for k, name in enumerate(self.info_names):
            infos[name] = info[:, k].copy()
            infos["_" + name] = mask.copy()
        return infos

    def _open_session(self):
        """The session, or a clear error once the env is closed."""
        if getattr(self, "session", None) is None:
            raise RuntimeError("this RemoteVectorEnv is closed; make a new one to step again")
        return self.session

    def reset(self, *, seed: Optional[Union[int, Sequence[int]]] = None, options: Optional[dict] = None):
        mask = None if options is None else options.get("reset_mask")
        ids = None if mask is None else [int(i) for i in np.flatnonzero(mask)]
        if ids == []:  # an all-false mask resets nothing (an empty env_ids would mean all envs)
            return observations.copy(self._obs), self._infos(np.zeros((self.num_envs, len(self.info_names)), np.float32),
                                                 np.zeros(self.num_envs, dtype=bool))
        if seed is not None and not isinstance(seed, (int, np.integer)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed list needs {self.num_envs} seeds, got {len(seed)}")
            # One call: env i gets exactly seed[i] (only the envs of the mask are reset).
            seed = list(seed) if ids is None else [seed[i] for i in ids]
        elif seed is not None:
            self._np_random_seed = seed
        r = self._open_session().reset(env_ids=ids, seed=seed)
        info = np.zeros((self.num_envs, len(self.info_names)), dtype=np.float32)
        self._obs = observations.put(self._obs, r.env_ids, r.observations(self._spec))
        info[r.env_ids] = r.info
        reset = np.zeros(self.num_envs, dtype=bool)
        reset[r.env_ids] = True
        return observations.copy(self._obs), self._infos(info, reset)

    def step(self, actions):
        actions = checked_actions(actions, self.action_space.shape, self.num_envs)
        self._clip_warning.check(actions, self.action_space)
        # Decode only what is returned, each array once, straight from the reply's bytes: at a
        # few milliseconds per step the client's Python work is a visible share of it.
        r = self._open_session().step_all_raw(actions)
        n = self.num_envs
        state = tensors.decode(r.obs)  # read-only views: kept as the envs' current rows, copied out
        pixels = tensors.decode(r.pixels) if r.HasField("pixels") else None
        obs = observations.compose(self.single_observation_space, state, pixels)
        reward = tensors.decode(r.reward).copy()
        terminated = tensors.decode(r.terminated, as_bool=True).copy()
        truncated = tensors.decode(r.truncated, as_bool=True).copy()
        if len(state) != n or len(reward) != n:
            raise RuntimeError(f"server answered {len(state)} rows for a step of {n} envs")
        infos = self._infos(tensors.decode(r.info), self._all)
        done = terminated | truncated
        if done.any():
            infos["end_reason"] = np.array(r.end_reasons, dtype=object)
            infos["_end_reason"] = done
        # The server sends no final tensors when no row has a final (final_obs has no rows).
        final_obs = tensors.decode(r.final_obs) if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP else ()
        if len(final_obs):
            has_final = tensors.decode(r.has_final, as_bool=True)
            final_info = tensors.decode(r.final_info)
            final_pixels = tensors.decode(r.final_pixels) if r.HasField("final_pixels") else None
            final_obs = observations.compose(self.single_observation_space, final_obs, final_pixels)
            obs_rows = np.empty(n, dtype=object)
            info_rows = np.empty(n, dtype=object)
            for i in np.flatnonzero(has_final):
                obs_rows[i] = observations.row(final_obs, i)
                info_rows[i] = {k: float(v) for k, v in zip(self.info_names, final_info[i])}
            infos["final_obs"] = obs_rows
            infos["_final_obs"] = has_final.copy()
            infos["final_info"] = info_rows
            infos["_final_info"] = has_final.copy()
        self._obs = obs  # reset and set_state write into a copy of it
        return observations.copy(obs), reward, terminated, truncated, infos

    def render(self):
        """Every env's current frame, uint8 [num_envs, H, W, 3] (render_mode "rgb_array"); None
        otherwise."""
        if self.render_mode != "rgb_array":
            return None
        return self._open_session().render(camera=self.render_camera, width=self.render_width,
                                   height=self.render_height)

    def get_state(self, env_ids: Optional[Sequence[int]] = None) -> list[bytes]:
        """Snapshots of all envs, or of `env_ids`: one opaque byte string per env, in that order."""
        return self._open_session().get_state(env_ids=None if env_ids is None else [int(i) for i in env_ids])

    def set_state(self, snapshots: Sequence[bytes], env_ids: Optional[Sequence[int]] = None):
        """Restores all envs, or `env_ids`, from `snapshots` (one per env, in that order) and
        returns `(obs, infos)` as `reset` does: the observations of all envs, the restored rows as
        they were when saved, and infos masked to the restored envs (with `end_reason` where the
        saved episode had ended). The others are untouched.

        Autoreset is the server's: a restored env whose saved episode had ended is reset by its
        next step (next-step mode), as the saved env would have been. A bad snapshot or a count
        other than the number of envs raises `ServerError` with code INVALID_ARGUMENT and changes
        no env.
        """
        ids = None if env_ids is None else [int(i) for i in env_ids]
        if ids == []:  # nothing to restore (an empty env_ids would mean all envs)
            if len(snapshots):
                raise ValueError(f"env_ids is empty but {len(snapshots)} snapshots were given")
            return observations.copy(self._obs), self._infos(np.zeros((self.num_envs, len(self.info_names)), np.float32),
                                                 np.zeros(self.num_envs, dtype=bool))
        r = self._open_session().set_state(snapshots, env_ids=ids)
        info = np.zeros((self.num_envs, len(self.info_names)), dtype=np.float32)
        self._obs = observations.put(self._obs, r.env_ids, r.observations(self._spec))
        info[r.env_ids] = r.info
        restored = np.zeros(self.num_envs, dtype=bool)
        restored[r.env_ids] = True
        infos = self._infos(info, restored)
        ended = np.zeros(self.num_envs, dtype=bool)
        ended[r.env_ids] = r.terminated | r.truncated
        if ended.any():
            reasons = np.full(self.num_envs, "", dtype=object)
            reasons[r.env_ids] = r.end_reasons
            infos["end_reason"] = reasons
            infos["_end_reason"] = ended
        return observations.copy(self._obs), infos

    def __enter__(self) -> "RemoteVectorEnv":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close_extras(self, **kwargs):
        if getattr(self, "session", None) is not None:
            self.session.close()
            self.session = None
        if getattr(self, "_own_client", False) and getattr(self, "client", None) is not None:
            self.client.close()
            self.client = None
