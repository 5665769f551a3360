"""What a Python env hands out as its observation, given the server's spec: the f32 state (as
always), the uint8 images of `obs_mode="pixels"`, or both as a Dict (`obs_mode="state+pixels"`:
`{"state": float32 [..., O], "pixels": uint8 [..., H, W, C]}`), batched or one row."""
from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np


def space(state: gym.spaces.Box, pixel_shape: Optional[tuple[int, int, int]]) -> gym.spaces.Space:
    """The single-env observation space: the state Box, the image Box, or a Dict of both."""
    if pixel_shape is None:
        return state
    pixels = gym.spaces.Box(low=0, high=255, shape=pixel_shape, dtype=np.uint8)
    if int(np.prod(state.shape)) == 0:
        return pixels
    return gym.spaces.Dict({"state": state, "pixels": pixels})


def compose(obs_space: gym.spaces.Space, state: np.ndarray, pixels: Optional[np.ndarray]) -> Any:
    """Rows of observations as `obs_space` describes them, from the reply's state rows and image
    rows (views, not copies)."""
    if isinstance(obs_space, gym.spaces.Dict):
        return {"state": state, "pixels": pixels}
    if obs_space.dtype == np.uint8:
        return pixels
    return state


def row(obs: Any, i: int) -> Any:
    """A copy of row `i`."""
    if isinstance(obs, dict):
        return {k: v[i].copy() for k, v in obs.items()}
    return obs[i].copy()


def copy(obs: Any) -> Any:
    """A copy of a batch."""
    if isinstance(obs, dict):
        return {k: v.copy() for k, v in obs.items()}
    return obs.copy()


def put(dst: Any, ids, src: Any) -> Any:
    """`dst` (a writable copy is made) with rows `ids` replaced by `src`'s rows."""
    dst = copy(dst)
    if isinstance(dst, dict):
        for k in dst:
            dst[k][ids] = src[k]
    else:
        dst[ids] = src
    return dst


def zeros(obs_space: gym.spaces.Space, n: int) -> Any:
    """A batch of `n` zero observations."""
    if isinstance(obs_space, gym.spaces.Dict):
        return {k: np.zeros((n,) + s.shape, dtype=s.dtype) for k, s in obs_space.spaces.items()}
    return np.zeros((n,) + obs_space.shape, dtype=obs_space.dtype)
