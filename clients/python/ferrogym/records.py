"""The records the client returns, as typed frozen dataclasses built from the protocol messages:
`StepResult` (rows of a reset or step), `Spec`, `ObservationField`, `ConfigField`, `EnvInfo`,
`Limits` and `ServerInfo`."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Optional

import gymnasium as gym
import numpy as np

from . import observations, tensors
from ._proto import ferrogym_pb2 as pb


def _box(spec: "pb.TensorSpec") -> gym.spaces.Box:
    low = tensors.decode(spec.low).astype(np.float32)
    high = tensors.decode(spec.high).astype(np.float32)
    return gym.spaces.Box(low=low, high=high, shape=tuple(spec.shape), dtype=np.float32)


@dataclass(frozen=True)
class ObservationField:
    """A named part of the flat observation: `obs[offset:offset + len]`."""

    name: str
    offset: int
    len: int
    doc: str


@dataclass(frozen=True)
class Spec:
    """What an env observes, accepts and reports, as the server describes it.

    `observation_space` is what the Python envs hand out: the f32 state Box, or with
    `obs_mode="pixels"` a uint8 image Box `[H, W, C]`, or with `obs_mode="state+pixels"` a Dict of
    both (`state`, `pixels`).
    """

    env_id: str
    observation_space: gym.spaces.Space
    action_space: gym.spaces.Box
    #: Names of the per-step info scalars (columns of `StepResult.info`), in order.
    info_names: tuple[str, ...]
    #: The info scalars that sum to the reward.
    reward_terms: tuple[str, ...]
    #: Simulated seconds per env step.
    control_period_s: float
    #: Physics steps per env step.
    physics_steps_per_step: int
    #: Episode limit in env steps.
    max_episode_steps: int
    #: Largest reward one step can earn (None when the env has no bound).
    reward_max_per_step: Optional[float]
    observation_fields: tuple[ObservationField, ...]
    #: The f32 state observation (empty with obs_mode "pixels").
    state_space: Optional[gym.spaces.Box] = None
    #: [H, W, C] of the images where the env observes pixels, else None.
    pixel_shape: Optional[tuple[int, int, int]] = None
    #: The camera the images come from ("" without images).
    pixel_camera: str = ""
    #: The protocol message it was built from.
    raw: Any = field(repr=False, compare=False, default=None)

    @classmethod
    def from_proto(cls, s: "pb.EnvSpec") -> "Spec":
        state = _box(s.observation)
        pixel_shape = (s.pixels.height, s.pixels.width, s.pixels.channels) if s.HasField("pixels") else None
        return cls(
            env_id=s.env_id,
            observation_space=observations.space(state, pixel_shape),
            state_space=state,
            pixel_shape=pixel_shape,
            pixel_camera=s.pixels.camera if pixel_shape else "",
            action_space=_box(s.action),
            info_names=tuple(i.name for i in s.info),
            reward_terms=tuple(i.name for i in s.info if i.reward_term),
            control_period_s=s.control_period_s,
            physics_steps_per_step=s.physics_steps_per_step,
            max_episode_steps=s.max_episode_steps,
            reward_max_per_step=s.reward_max_per_step if s.HasField("reward_max_per_step") else None,
            observation_fields=tuple(ObservationField(f.name, f.offset, f.len, f.doc) for f in s.observation.fields),
            raw=s,
        )


@dataclass(frozen=True)
class ConfigField:
    """One config field of an env (a keyword argument of `RemoteEnv`/`RemoteVectorEnv`)."""

    name: str
    #: The server's type, e.g. "u32", "f64", "String".
    type_name: str
    #: The default value (decoded from JSON).
    default: Any
    #: Unit, empty when dimensionless.
    unit: str
    doc: str
    #: Accepted values of an enumerated field; empty otherwise.
    choices: tuple[str, ...]

    @classmethod
    def from_proto(cls, f: "pb.ConfigField") -> "ConfigField":
        return cls(f.name, f.type_name, json.loads(f.default_json), f.unit, f.doc, tuple(f.choices))


@dataclass(frozen=True)
class EnvInfo:
    """A registered env: id, summary, config fields, and its spec with the default config (None
    when it cannot be built, with the reason in `spec_error`)."""

    id: str
    summary: str
    config: tuple[ConfigField, ...]
    spec: Optional[Spec]
    spec_error: str

    @classmethod
    def from_proto(cls, e: "pb.EnvDescription") -> "EnvInfo":
        return cls(
            id=e.id,
            summary=e.summary,
            config=tuple(ConfigField.from_proto(f) for f in e.config),
            spec=Spec.from_proto(e.default_spec) if e.HasField("default_spec") else None,
            spec_error=e.default_spec_error,
        )


@dataclass(frozen=True)
class Limits:
    """A server's caps."""

    max_sessions: int
    max_envs_per_session: int
    max_total_envs: int
    max_message_bytes: int
    idle_timeout_s: float
    max_threads_per_session: int
    #: Memory budget (bytes of MuJoCo models and mjData arenas) over all sessions.
    max_memory_bytes: int = 0
    #: Memory budget of one session (bytes); also what compiling a client's model may use.
    max_session_memory_bytes: int = 0
    #: Longest a compile of a client's model may take (s).
    compile_timeout_s: float = 0.0

    @classmethod
    def from_proto(cls, m: "pb.Limits") -> "Limits":
        return cls(m.max_sessions, m.max_envs_per_session, m.max_total_envs, m.max_message_bytes,
                   m.idle_timeout_s, m.max_threads_per_session, m.max_memory_bytes,
                   m.max_session_memory_bytes, m.compile_timeout_s)


@dataclass(frozen=True)
class ServerInfo:
    """Versions, capabilities, limits and current usage of a server."""

    ferrogym_version: str
    mujoco_version: str
    protocol_version: int
    capabilities: tuple[str, ...]
    limits: Limits
    #: Open sessions.
    sessions: int
    #: Envs over all sessions.
    total_envs: int
    #: Bytes of the memory budget the live sessions hold.
    memory_bytes: int = 0
    #: The MuJoCo 2.2.2 build the server runs on: "official" (with AVX), "debian" or "custom".
    mujoco_library: str = ""
    #: SHA-256 of that library file (hex).
    mujoco_library_sha256: str = ""

    @classmethod
    def from_proto(cls, r: "pb.ServerInfo") -> "ServerInfo":
        return cls(r.ferrogym_version, r.mujoco_version, r.protocol_version, tuple(r.capabilities),
                   Limits.from_proto(r.limits), r.sessions, r.total_envs, r.memory_bytes,
                   r.mujoco_library, r.mujoco_library_sha256)


@dataclass(frozen=True, eq=False)
class StepResult:
    """Rows of a reset or step; row r belongs to env `env_ids[r]`.

    The arrays are read-only views over the reply's bytes (numpy.frombuffer, no copy); copy one
    to change it. `final_obs` and `final_info` hold the finished episodes' last observation and
    info where `has_final` (same-step autoreset), and are None when no row has a final (the
    server then sends them empty).
    """

    #: int64 [rows].
    env_ids: np.ndarray
    #: float32 [rows, *observation shape].
    obs: np.ndarray
    #: float32 [rows].
    reward: np.ndarray
    #: bool [rows]: the episode reached a terminal state.
    terminated: np.ndarray
    #: bool [rows]: the episode was cut (time limit, blow-up).
    truncated: np.ndarray
    #: float32 [rows, len(spec.info_names)].
    info: np.ndarray
    #: bool [rows]: the row's observation is an episode's first.
    is_first: np.ndarray
    #: bool [rows]: same-step autoreset happened in this row.
    has_final: np.ndarray
    #: float32 [rows, *observation shape] (meaningful where has_final), or None.
    final_obs: Optional[np.ndarray]
    #: float32 [rows, len(spec.info_names)] (meaningful where has_final), or None.
    final_info: Optional[np.ndarray]
    #: Per row: "" while running, else why the episode ended (e.g. "time_limit").
    end_reasons: tuple[str, ...]
    #: float64 [rows]: return of the episode so far (the finished one where it ended).
    episode_return: np.ndarray
    #: uint32 [rows]: length of the episode so far in env steps.
    episode_length: np.ndarray
    #: uint8 [rows, H, W, C] where the env observes pixels, else None.
    pixels: Optional[np.ndarray] = None
    #: uint8 [rows, H, W, C] (meaningful where has_final), or None.
    final_pixels: Optional[np.ndarray] = None

    @classmethod
    def from_proto(cls, r: "pb.StepResult") -> "StepResult":
        decode = tensors.decode
        return cls(
            env_ids=np.fromiter(r.env_ids, dtype=np.int64, count=len(r.env_ids)),
            obs=decode(r.obs),
            reward=decode(r.reward),
            terminated=decode(r.terminated, as_bool=True),
            truncated=decode(r.truncated, as_bool=True),
            info=decode(r.info),
            is_first=decode(r.is_first, as_bool=True),
            has_final=decode(r.has_final, as_bool=True),
            final_obs=_rows_or_none(decode(r.final_obs)),
            final_info=_rows_or_none(decode(r.final_info)),
            end_reasons=tuple(r.end_reasons),
            episode_return=decode(r.episode_return),
            episode_length=decode(r.episode_length),
            pixels=decode(r.pixels) if r.HasField("pixels") else None,
            final_pixels=_rows_or_none(decode(r.final_pixels)) if r.HasField("final_pixels") else None,
        )

    def observations(self, spec: "Spec") -> Any:
        """The rows' observations as `spec.observation_space` describes them."""
        return observations.compose(spec.observation_space, self.obs, self.pixels)

    def __repr__(self) -> str:
        return f"StepResult(env_ids={self.env_ids.tolist()}, reward={self.reward.tolist()})"


def _rows_or_none(a: np.ndarray) -> Optional[np.ndarray]:
    """None for a tensor without rows (how the server says: no row has a final)."""
    return a if a.shape[0] else None
