"""A Stable-Baselines3 VecEnv over `RemoteVectorEnv` (one batched server session).

SB3 expects same-step autoreset: when an env's episode ends, `step_wait` returns the new
episode's first observation and puts the last one in `infos[i]["terminal_observation"]`, with
`infos[i]["TimeLimit.truncated"]` telling truncation from termination (SB3 then bootstraps).

State snapshots: `get_state(indices)` / `set_state(snapshots, indices)` (between a `step_wait`
and the next `step_async`) save and restore envs on the server, episode return and length
included. SB3's own bookkeeping is not in a snapshot: wrappers such as `VecMonitor` (per-env episode
returns and lengths) or `VecNormalize` (running statistics, discounted returns) are not rewound by
a restore, so the episode they report across one mixes the two runs.
"""
from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .vector import RemoteVectorEnv


class FerroGymVecEnv(VecEnv):
    """`FerroGymVecEnv("panda-reach", num_envs=4, address=..., task="task1")` (over a server), or
    `FerroGymVecEnv("panda-reach", num_envs=4, local=True, ...)` (in this process: a
    `LocalVectorEnv`), or wrap an existing `RemoteVectorEnv` / `LocalVectorEnv` created with
    `autoreset_mode="same-step"`. The local backend's arrays are copied for SB3 (`copy=True`):
    SB3 keeps observations across steps."""

    def __init__(self, env_id: str = "panda-reach", num_envs: int = 4, venv=None, local: bool = False, **kwargs):
        if venv is None and local:
            from .local import LocalVectorEnv

            venv = LocalVectorEnv(env_id, num_envs=num_envs, autoreset_mode="same-step", copy=True, **kwargs)
        elif venv is None:
            venv = RemoteVectorEnv(env_id, num_envs=num_envs, autoreset_mode="same-step", **kwargs)
        elif venv.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ValueError("FerroGymVecEnv needs a vector env with autoreset_mode='same-step'")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: Optional[np.ndarray] = None

    def reset(self) -> np.ndarray:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        if seeds is not None:
            # SB3 seeds env i with seed + i already; pass each env its own seed.
            seeds = [int(s) if s is not None else 0 for s in seeds]
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        out: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            info = {name: float(infos[name][i]) for name in self.venv.info_names}
            if dones[i]:
                info["terminal_observation"] = infos["final_obs"][i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                if "end_reason" in infos:
                    info["end_reason"] = infos["end_reason"][i]
            out.append(info)
        return obs, rewards, dones, out

    def get_state(self, indices=None) -> list[bytes]:
        """Snapshots of all envs, or of `indices` (see `RemoteVectorEnv.get_state`)."""
        return self.venv.get_state(None if indices is None else list(self._get_indices(indices)))

    def set_state(self, snapshots: Sequence[bytes], indices=None) -> np.ndarray:
        """Restores all envs, or `indices`, and returns the observations of all envs (the
        restored ones as saved), as `reset` would. Call it between a `step_wait` and the next
        `step_async`: a pending action would be applied to the restored state."""
        obs, _ = self.venv.set_state(snapshots, None if indices is None else list(self._get_indices(indices)))
        return obs

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError("ferrogym server envs have no settable attributes")

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise AttributeError(f"ferrogym server envs have no method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def _get_indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
