"""`LocalVectorEnv` / `make_vec`: ferrogym's batch engine inside this Python process (the
`ferrogym._native` extension), no server to start.

    import ferrogym
    venv = ferrogym.make_vec("panda-reach", num_envs=16, num_threads=2, seed=0, task="task1")
    obs, infos = venv.reset()
    obs, reward, terminated, truncated, infos = venv.step(actions)

The engine steps on its own thread pool with the GIL released. Its results are written into
numpy arrays that the env owns, made once: with `copy=False` (the default) `step`, `reset`,
`recv` and `set_state` hand out those very arrays (or, for a partial `recv`, views of their first
rows), at the same addresses every call, **overwritten by the next call** — copy what you keep
(`obs.copy()`), or make the env with `copy=True` to get fresh arrays each call. Autoreset,
seeding, info keys and snapshots are as in `RemoteVectorEnv`; the same seed and actions give
bit-identical trajectories on both. EnvPool's asynchronous pair is `send(actions, env_ids)` /
`recv()` with `batch_size`.

`LocalEnv` is one env of the engine as a `gymnasium.Env` (what `gymnasium.make` gives without an
address); it hands out copies, as Gymnasium's single envs do.
"""
from __future__ import annotations

import json
import os
import pathlib
from typing import Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import observations
from .env import info_dict, single_action
from .vector import _MODES, _mode_name, checked_actions

def _native():
    """The extension (built by scripts/setup.sh), imported on first use: `import ferrogym` for
    the remote client does not load MuJoCo into the process."""
    from . import _native as native
    return native


def available() -> bool:
    """True when the in-process engine (the `ferrogym._native` extension) is installed."""
    try:
        _native()
    except ImportError:
        return False
    return True


def _default_models_dir() -> str:
    env = os.environ.get("FERROGYM_MODELS_DIR")
    if env:
        return env
    repo = pathlib.Path(__file__).resolve().parents[3] / "models"
    return str(repo) if repo.is_dir() else "models"


def _bounds(values, fill: float) -> np.ndarray:
    # The engine's JSON writes ±inf bounds as null.
    return np.array([fill if v is None else v for v in values], dtype=np.float32)


def _box(t: dict) -> gym.spaces.Box:
    shape = tuple(t["shape"])
    low = _bounds(t["low"], -np.inf).reshape(shape)
    high = _bounds(t["high"], np.inf).reshape(shape)
    return gym.spaces.Box(low=low, high=high, shape=shape, dtype=np.float32)


class LocalVectorEnv(gym.vector.VectorEnv):
    """N envs of `env_id` stepped in this process (see the module docs)."""

    def __init__(self, env_id: str, num_envs: int = 1, *, num_threads: int = 0, seed: Optional[int] = None,
                 autoreset_mode: Union[str, AutoresetMode] = "next-step", copy: bool = False,
                 models_dir: Optional[str] = None, **config):
        try:
            native = _native()
        except ImportError as e:
            raise RuntimeError(f"ferrogym's in-process engine is not installed ({e}); run scripts/setup.sh, "
                               "or use RemoteVectorEnv with a server") from e
        mode = _mode_name(autoreset_mode)
        self._batch = native.NativeBatch(env_id, int(num_envs), json.dumps(config), int(num_threads), mode,
                                          models_dir or _default_models_dir())
        spec = json.loads(self._batch.spec_json)
        self.spec_json = spec
        self.env_id = env_id
        self.num_envs = int(num_envs)
        self._copy = bool(copy)
        state = _box(spec["observation"])
        pixels = spec.get("pixels")
        pixel_shape = (pixels["height"], pixels["width"], pixels["channels"]) if pixels else None
        self.single_observation_space = observations.space(state, pixel_shape)
        self.single_action_space = _box(spec["action"])
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.info_names = tuple(i["name"] for i in spec["info"])
        self.metadata = {"autoreset_mode": _MODES[mode], "render_fps": max(1, round(1.0 / spec["control_period_s"]))}
        self._buf = self._batch.buffers()
        self._seed = seed
        self._first_reset = True
        self._masks: dict[int, np.ndarray] = {}

    # --- the arrays -------------------------------------------------------------------------
    def _rows(self, name: str, rows: int):
        a = self._buf[name]
        a = a if rows == self.num_envs else a[:rows]
        return a.copy() if self._copy else a

    def _obs(self, rows: int, final: bool = False):
        prefix = "final_" if final else ""
        def rows_of(a):
            return a if a is None or rows == self.num_envs else a[:rows]
        state = rows_of(self._buf[prefix + "obs"])
        pixels = rows_of(self._buf.get(prefix + "pixels"))
        obs = observations.compose(self.single_observation_space, state, pixels)
        return observations.copy(obs) if (self._copy or final) else obs

    def _all_rows(self, rows: int) -> np.ndarray:
        """A read-only all-true mask of `rows` rows, made once per row count."""
        mask = self._masks.get(rows)
        if mask is None:
            mask = np.ones(rows, dtype=bool)
            mask.flags.writeable = False
            self._masks[rows] = mask
        return mask

    def _infos(self, rows: int) -> dict:
        info = self._buf["info"][:rows]
        infos = {}
        mask = self._all_rows(rows)
        for k, name in enumerate(self.info_names):
            infos[name] = info[:, k].copy()
            infos["_" + name] = mask
        # The engine says whether any row ended or has a final: no numpy reductions per step.
        if self._batch.any_ended:  # the reasons cross from Rust only when some episode ended
            infos["end_reason"] = np.array(self._batch.end_reasons, dtype=object)
            infos["_end_reason"] = self._buf["terminated"][:rows] | self._buf["truncated"][:rows]
        if self._batch.any_final:
            has_final = self._buf["has_final"][:rows]
            final = self._obs(rows, final=True)
            final_info = self._buf["final_info"][:rows]
            obs_rows = np.empty(rows, dtype=object)
            info_rows = np.empty(rows, dtype=object)
            for i in np.flatnonzero(has_final):
                obs_rows[i] = observations.row(final, i)
                info_rows[i] = {k: float(v) for k, v in zip(self.info_names, final_info[i])}
            infos["final_obs"], infos["_final_obs"] = obs_rows, has_final.copy()
            infos["final_info"], infos["_final_info"] = info_rows, has_final.copy()
        return infos

    def _result(self, rows: int):
        return (self._obs(rows), self._rows("reward", rows), self._rows("terminated", rows),
                self._rows("truncated", rows), self._infos(rows))

    # --- the VectorEnv API ------------------------------------------------------------------
    def reset(self, *, seed: Optional[Union[int, Sequence[int]]] = None, options: Optional[dict] = None):
        mask = None if options is None else options.get("reset_mask")
        ids = None if mask is None else [int(i) for i in np.flatnonzero(mask)]
        if seed is None and self._first_reset:
            seed = self._seed
        self._first_reset = False
        # A masked reset answers only its envs' rows: the others keep their last observation.
        before = None if ids is None else observations.copy(self._obs(self.num_envs))
        if ids == []:
            return before, {}
        if seed is not None and not isinstance(seed, (int, np.integer)):
            if len(seed) != self.num_envs:
                raise ValueError(f"seed list needs {self.num_envs} seeds, got {len(seed)}")
            seeds = [int(s) for s in seed] if ids is None else [int(seed[i]) for i in ids]
            rows = self._batch.reset(env_ids=ids, seeds=seeds)
        else:
            rows = self._batch.reset(env_ids=ids, seed=None if seed is None else int(seed))
        if ids is None:
            return self._obs(rows), self._infos(rows)
        obs = observations.put(before, ids, self._obs(rows))
        return obs, {"_reset": np.isin(np.arange(self.num_envs), ids)}

    def step(self, actions):
        actions = checked_actions(actions, self.action_space.shape, self.num_envs)
        rows = self._batch.step(actions.reshape(self.num_envs, -1))
        return self._result(rows)

    def send(self, actions, env_ids: Sequence[int]):
        """EnvPool's send: starts `env_ids` stepping with `actions` (one row each) and returns."""
        ids = [int(i) for i in env_ids]
        a = checked_actions(actions, (len(ids),) + self.single_action_space.shape, len(ids))
        self._batch.send(a.reshape(len(ids), -1), ids)

    def recv(self, batch_size: Optional[int] = None):
        """EnvPool's recv: the first `batch_size` envs (default all in flight) to finish, as
        `(obs, reward, terminated, truncated, infos)` with `infos["env_id"]` naming each row."""
        rows = self._batch.recv(int(batch_size) if batch_size is not None else self.num_envs)
        out = self._result(rows)
        out[4]["env_id"] = self._rows("env_ids", rows).astype(np.int64)
        return out

    def get_state(self, env_ids: Optional[Sequence[int]] = None) -> list[bytes]:
        """Snapshots of all envs, or of `env_ids` (the same format as the server's: a snapshot
        restores into a local or a remote env of the same id and config)."""
        return self._batch.get_state(None if env_ids is None else [int(i) for i in env_ids])

    def set_state(self, snapshots: Sequence[bytes], env_ids: Optional[Sequence[int]] = None):
        """Restores envs; returns `(obs, infos)` of the restored rows as they were saved."""
        rows = self._batch.set_state([bytes(s) for s in snapshots],
                                     None if env_ids is None else [int(i) for i in env_ids])
        return self._obs(rows), self._infos(rows)

    def render(self, env_ids: Optional[Sequence[int]] = None, camera: str = "", width: int = 320,
               height: int = 240) -> np.ndarray:
        """Frames of every env (or `env_ids`), uint8 [rows, height, width, 3], drawn headlessly
        in this process (camera "" is the env's default; the env's markers are drawn)."""
        return self._batch.render(None if env_ids is None else [int(i) for i in env_ids], camera, int(width), int(height))

    def close_extras(self, **kwargs):
        batch = getattr(self, "_batch", None)  # absent when the constructor failed
        if batch is not None:
            batch.close()


class LocalEnv(gym.Env):
    """One env of `env_id` stepped in this process: `RemoteEnv`'s interface without a server.

    Keyword arguments are `render_mode` ("rgb_array" or None), `render_camera`, `render_width`,
    `render_height` (as in `RemoteEnv`), `models_dir`, and the env's config fields. Episodes end
    as on the server (no autoreset: reset after one ends); the info dict holds the env's named
    per-step scalars and `end_reason` when it ended. The arrays returned are the env's to give
    away (copies), as a Gymnasium env's are.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, env_id: str = "panda-reach", render_mode: Optional[str] = None, render_camera: str = "",
                 render_width: int = 320, render_height: int = 240, models_dir: Optional[str] = None, **config):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self._venv = LocalVectorEnv(env_id, 1, num_threads=1, autoreset_mode="disabled", copy=True,
                                    models_dir=models_dir, **config)
        self.env_id = env_id
        self.observation_space = self._venv.single_observation_space
        self.action_space = self._venv.single_action_space
        self.info_names = self._venv.info_names
        self.metadata = {**self.metadata, "render_fps": self._venv.metadata["render_fps"]}
        self.render_mode = render_mode
        self.render_camera, self.render_width, self.render_height = render_camera, render_width, render_height
        self._first_reset = True

    def _info(self) -> dict:
        buf = self._venv._buf
        ended = bool(buf["terminated"][0] or buf["truncated"][0])
        return info_dict(self.info_names, buf["info"][0], self._venv._batch.end_reasons[0] if ended else "")

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is None and self._first_reset:
            # As RemoteEnv (and Gymnasium): a first unseeded reset starts from a random seed,
            # later unseeded resets continue the env's stream.
            seed = int(self.np_random.integers(0, 2**63 - 1))
        self._first_reset = False
        obs, _ = self._venv.reset(seed=None if seed is None else [int(seed)])
        return observations.row(obs, 0), self._info()

    def step(self, action):
        action = single_action(action, self.action_space)
        obs, reward, terminated, truncated, _ = self._venv.step(action[None])
        return observations.row(obs, 0), float(reward[0]), bool(terminated[0]), bool(truncated[0]), self._info()

    def render(self):
        """The env's current frame, uint8 [H, W, 3] (render_mode "rgb_array"); None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        return self._venv.render([0], self.render_camera, self.render_width, self.render_height)[0]

    def get_state(self) -> bytes:
        """A snapshot of this env (restores into a local or a remote env of the same id and config)."""
        return self._venv.get_state()[0]

    def set_state(self, snapshot: bytes):
        """Restores the env and returns `(obs, info)` as they were when the snapshot was taken."""
        obs, _ = self._venv.set_state([snapshot])
        self._first_reset = False
        return observations.row(obs, 0), self._info()

    def close(self):
        self._venv.close()


def make_vec(env_id: str, num_envs: int = 1, num_threads: int = 0, seed: Optional[int] = None,
             **kwargs) -> LocalVectorEnv:
    """EnvPool-style constructor of a `LocalVectorEnv` (see the module docs)."""
    return LocalVectorEnv(env_id, num_envs, num_threads=num_threads, seed=seed, **kwargs)
