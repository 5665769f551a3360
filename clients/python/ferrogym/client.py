"""`Client`: server info, env list with specs, sessions. Server errors become `ServerError`
exceptions that keep the gRPC status code and message."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import grpc
import gymnasium as gym
import numpy as np

from . import tensors
from ._proto import ferrogym_pb2 as pb
from ._proto import ferrogym_pb2_grpc as pb_grpc

DEFAULT_ADDRESS = "127.0.0.1:50051"

AUTORESET_MODES = {
    "next-step": pb.AUTORESET_MODE_NEXT_STEP,
    "same-step": pb.AUTORESET_MODE_SAME_STEP,
    "disabled": pb.AUTORESET_MODE_DISABLED,
}


class ServerError(Exception):
    """An error the server answered with: `code` is the grpc.StatusCode, `details` its message."""

    def __init__(self, code: grpc.StatusCode, details: str):
        super().__init__(f"{code.name}: {details}")
        self.code = code
        self.details = details


def _box(spec: "pb.TensorSpec") -> gym.spaces.Box:
    low = tensors.decode(spec.low).astype(np.float32)
    high = tensors.decode(spec.high).astype(np.float32)
    return gym.spaces.Box(low=low, high=high, shape=tuple(spec.shape), dtype=np.float32)


@dataclass
class Spec:
    """What an env observes, accepts and reports, as the server describes it."""

    env_id: str
    observation_space: gym.spaces.Box
    action_space: gym.spaces.Box
    info_names: list[str]
    reward_terms: list[str]
    control_period_s: float
    max_episode_steps: int
    #: Largest reward one step can earn (None when the env has no bound).
    reward_max_per_step: Optional[float]
    observation_fields: list[tuple[str, int, int, str]]
    raw: Any = field(repr=False, default=None)

    @classmethod
    def from_proto(cls, s: "pb.EnvSpec") -> "Spec":
        return cls(
            env_id=s.env_id,
            observation_space=_box(s.observation),
            action_space=_box(s.action),
            info_names=[i.name for i in s.info],
            reward_terms=[i.name for i in s.info if i.reward_term],
            control_period_s=s.control_period_s,
            max_episode_steps=s.max_episode_steps,
            reward_max_per_step=s.reward_max_per_step if s.HasField("reward_max_per_step") else None,
            observation_fields=[(f.name, f.offset, f.len, f.doc) for f in s.observation.fields],
            raw=s,
        )


@dataclass
class EnvInfo:
    """A registered env: id, summary, config fields (name, type, default, unit, doc), default spec."""

    id: str
    summary: str
    config: list[dict]
    spec: Optional[Spec]
    spec_error: str


class StepResult:
    """Rows of a reset or step; row r belongs to env `env_ids[r]`.

    Fields (numpy arrays, decoded on first access with numpy.frombuffer): env_ids, obs, reward,
    terminated, truncated, info (rows × info names), is_first, has_final, final_obs, final_info,
    episode_return, episode_length; end_reasons is a list of strings ("" while running).
    """

    _BOOL = {"terminated", "truncated", "is_first", "has_final"}
    _TENSORS = {"obs", "reward", "terminated", "truncated", "info", "is_first", "has_final",
                "final_obs", "final_info", "episode_return", "episode_length"}

    def __init__(self, msg: "pb.StepResult"):
        self._msg = msg

    @classmethod
    def from_proto(cls, r: "pb.StepResult") -> "StepResult":
        return cls(r)

    def __getattr__(self, name: str):
        if name in StepResult._TENSORS:
            value = tensors.decode(getattr(self._msg, name), as_bool=name in StepResult._BOOL)
        elif name == "env_ids":
            value = np.array(list(self._msg.env_ids), dtype=np.int64)
        elif name == "end_reasons":
            value = list(self._msg.end_reasons)
        else:
            raise AttributeError(name)
        self.__dict__[name] = value  # decoded once
        return value

    def __repr__(self) -> str:
        return f"StepResult(env_ids={self.env_ids.tolist()}, reward={self.reward.tolist()})"


class Session:
    """N envs on the server. Use as a context manager, or call close()."""

    def __init__(self, client: "Client", resp: "pb.CreateSessionResponse"):
        self._client = client
        self.id = resp.session_id
        self.spec = Spec.from_proto(resp.spec)
        self.num_envs = resp.num_envs
        self.threads = resp.threads
        self.autoreset = {v: k for k, v in AUTORESET_MODES.items()}[resp.autoreset]
        self.closed = False

    def reset(self, env_ids: Optional[Sequence[int]] = None, seed: Optional[int] = None) -> StepResult:
        """Resets all envs, or `env_ids`; with `seed`, env i is seeded with seed + i."""
        req = pb.ResetRequest(session_id=self.id, env_ids=list(env_ids or []))
        if seed is not None:
            req.seed = int(seed) % (1 << 64)
        return StepResult.from_proto(self._client._rpc("Reset", req).result)

    def step(self, actions, env_ids: Optional[Sequence[int]] = None, batch_size: Optional[int] = None) -> StepResult:
        """Steps all envs with actions [num_envs, ...]; or, async, sends `env_ids` and returns the
        first `batch_size` envs to finish (default len(env_ids); 0 returns at once)."""
        req = pb.StepRequest(session_id=self.id, actions=tensors.encode_f32(actions), env_ids=list(env_ids or []))
        if batch_size is not None:
            req.batch_size = batch_size
        return StepResult.from_proto(self._client._rpc("Step", req).result)

    def close(self) -> None:
        """Frees the session on the server (idempotent)."""
        if not self.closed:
            self.closed = True
            try:
                self._client._rpc("CloseSession", pb.CloseSessionRequest(session_id=self.id))
            except ServerError as e:
                if e.code != grpc.StatusCode.NOT_FOUND:
                    raise

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Client:
    """A connection to a ferrogym server.

    `address` is host:port (default 127.0.0.1:50051); `token` is sent as
    `authorization: Bearer TOKEN`; `root_certificates` (PEM bytes) switches to TLS.
    """

    def __init__(self, address: str = DEFAULT_ADDRESS, token: Optional[str] = None,
                 root_certificates: Optional[bytes] = None, timeout: Optional[float] = None):
        self.address = address
        self.timeout = timeout
        options = [("grpc.max_receive_message_length", 256 << 20), ("grpc.max_send_message_length", 256 << 20)]
        if root_certificates is not None:
            creds = grpc.ssl_channel_credentials(root_certificates=root_certificates)
            self._channel = grpc.secure_channel(address, creds, options=options)
        else:
            self._channel = grpc.insecure_channel(address, options=options)
        self._stub = pb_grpc.FerroGymStub(self._channel)
        self._metadata = (("authorization", f"Bearer {token}"),) if token else ()

    def _rpc(self, name: str, request):
        fn = getattr(self._stub, name)
        try:
            return fn(request, metadata=self._metadata, timeout=self.timeout)
        except grpc.RpcError as e:
            raise ServerError(e.code(), e.details() or "") from None

    def server_info(self) -> dict:
        """Versions, capabilities, limits and current usage."""
        r = self._rpc("GetServerInfo", pb.GetServerInfoRequest())
        return {
            "ferrogym_version": r.ferrogym_version,
            "mujoco_version": r.mujoco_version,
            "protocol_version": r.protocol_version,
            "capabilities": list(r.capabilities),
            "limits": {f.name: getattr(r.limits, f.name) for f in r.limits.DESCRIPTOR.fields},
            "sessions": r.sessions,
            "total_envs": r.total_envs,
        }

    def list_envs(self) -> list[EnvInfo]:
        """The registered envs with config schemas and default specs."""
        r = self._rpc("ListEnvs", pb.ListEnvsRequest())
        out = []
        for e in r.envs:
            config = [{"name": f.name, "type": f.type_name, "default": json.loads(f.default_json),
                       "unit": f.unit, "doc": f.doc} for f in e.config]
            spec = Spec.from_proto(e.default_spec) if e.HasField("default_spec") else None
            out.append(EnvInfo(e.id, e.summary, config, spec, e.default_spec_error))
        return out

    def create_session(self, env_id: str, num_envs: int = 1, config: Optional[dict] = None,
                       seed: Optional[int] = None, autoreset: str = "next-step", threads: int = 0) -> Session:
        """Creates `num_envs` envs of `env_id` with `config` (a dict of config fields)."""
        if autoreset not in AUTORESET_MODES:
            raise ValueError(f"autoreset must be one of {sorted(AUTORESET_MODES)}, got {autoreset!r}")
        req = pb.CreateSessionRequest(env_id=env_id, num_envs=num_envs, config_json=json.dumps(config or {}),
                                      autoreset=AUTORESET_MODES[autoreset], threads=threads)
        if seed is not None:
            req.seed = int(seed) % (1 << 64)
        return Session(self, self._rpc("CreateSession", req))

    def close(self) -> None:
        """Closes the channel (sessions stay until closed or reclaimed by the idle timeout)."""
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
