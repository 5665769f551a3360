"""Ray RLlib over one or several ferrogym servers (extra `rllib`: `pip install ferrogym[rllib]`).

RLlib's new API stack samples with `SingleAgentEnvRunner`s; with this module each runner steps
one `RemoteVectorEnv`, that is one batched server session of `num_envs_per_env_runner` envs, on
one of a list of server addresses:

    from ray.rllib.algorithms.ppo import PPOConfig
    import ferrogym.rllib

    config = ferrogym.rllib.configure(
        PPOConfig(), "ferrogym/PandaReach-v0",
        addresses=["10.0.0.5:50051", "10.0.0.6:50051"], num_env_runners=4,
        num_envs_per_env_runner=16, token="...", root_certificates=open("ca.pem", "rb").read(),
        env_config={"task": "task1"})
    algo = config.build_algo()
    result = algo.train()          # result["env_runners"]["episode_return_mean"], ...

What `configure` sets, and why:

- `gym_env_vectorize_mode="vector_entry_point"`: `gym.make_vec` calls the ferrogym vector entry
  point, so a runner opens one session of N envs (the default "sync" mode would open N
  single-env sessions and step them one call each).
- Next-step autoreset, which `SingleAgentEnvRunner` assumes without checking: the env is created
  with it, the server's answer is checked, and an `autoreset_mode` other than next-step in
  `env_config` is refused.
- The env: `configure` registers a `FerrogymEnvCreator` with Tune's registry under
  "ferrogym/NAME-v0@rllib-HASH" and sets that as `config.env`; its runners are
  `FerrogymEnvRunner`s (a `SingleAgentEnvRunner` that tells the creator its worker index).
- Spreading: env runner k (worker index k >= 1) starts on `addresses[(k - 1) % len(addresses)]`,
  so K runners over S servers land round robin. Token and TLS root certificates go to every env.
- Faults: a server that goes away (a call answers UNAVAILABLE, or DEADLINE_EXCEEDED past
  `rpc_timeout_s`) makes the env raise RLlib's `StepFailedRecreateEnvError`; with
  `restart_failed_sub_environments=True` (set here) RLlib rebuilds the env, and the rebuilt env
  goes to the next address in the list that accepts a session (wrapping round). RLlib drops the
  runner's episodes in flight and samples on; episodes that had ended are kept.
- Episode ledger: every ended episode carries `info["ferrogym_episode"]`, a key
  "ADDRESS|SESSION|ENV|N" (N counts the episodes of that env of that session from 0); an
  `on_episode_end` callback logs the keys under `result["env_runners"]["ferrogym"]["episodes"]`
  (one list per iteration) and counts per server under `...["ferrogym"]["episodes_per_server"]`.

In-process sampling: `addresses="local"` has each runner step a `LocalVectorEnv` (the engine in
the runner's own process, the `ferrogym._native` extension; no server), with the same next-step
autoreset and episode keys ("local|PID-N|ENV|N"); there is no server to lose, so no failover.

A Ray cluster of several node processes on this machine, every one bound to 127.0.0.1 (tests,
examples, one-machine runs), is `ferrogym.ray_cluster.LocalRayCluster` (still importable from here).
"""
from __future__ import annotations

import hashlib
import logging
import os
import re
from typing import Any, Mapping, Optional, Sequence, Union

import grpc
import gymnasium as gym
import numpy as np

try:
    from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
    from ray.rllib.env.env_errors import StepFailedRecreateEnvError
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner
    from ray.tune.registry import register_env
except ImportError as e:  # pragma: no cover - depends on the installation
    raise ImportError("ferrogym.rllib needs Ray RLlib: pip install 'ferrogym[rllib]' "
                      f"(ray[rllib]>=2.61 and torch) ({e})") from e

from .client import Client, ServerError
from .ray_cluster import LocalRayCluster  # noqa: F401  (its old home; kept importable)
from .registration import ENV_NAMES, gym_name
from .local import LocalVectorEnv
from .vector import RemoteVectorEnv

_log = logging.getLogger(__name__)

__all__ = [
    "RLlibVectorEnv", "FerrogymEnvCreator", "FerrogymEnvRunner", "configure", "ppo_config",
    "server_env_id", "start_address_index", "log_episode_keys", "EPISODE_INFO_KEY",
    "RECREATE_CODES", "LocalRayCluster",
]

#: The info key that carries an ended episode's ledger key.
EPISODE_INFO_KEY = "ferrogym_episode"
#: gRPC codes that mean "this server is gone": the env raises `StepFailedRecreateEnvError`.
RECREATE_CODES = frozenset({grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED})
# The env-config key through which FerrogymEnvRunner tells the creator which runner asks and
# which address its last env used (RLlib hands the vector entry point a plain dict that has lost
# the EnvContext's worker index).
_RUNNER_KEY = "__ferrogym_runner__"
# Keys of env_config that are connection settings, not env config fields.
_CONNECTION_KEYS = ("address", "addresses", "token", "client", "root_certificates", "num_envs")
_ADDRESS = re.compile(r"^(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+):[0-9]{1,5}$")


def server_env_id(env: str) -> str:
    """The server env id of `env`: a Gymnasium name whose vector entry point is ferrogym's (e.g.
    "ferrogym/PandaReach-v0", or any name `ferrogym.register` made) or a server id ("panda-reach").

    Raises ValueError for a Gymnasium name that is not a ferrogym env."""
    if not isinstance(env, str) or not env:
        raise ValueError(f"env must be a ferrogym Gymnasium name or server env id, got {env!r}")
    if env in ENV_NAMES:
        return env
    if env not in gym.registry:
        if "/" not in env:
            return env  # a server env id the server will check (ServerError NOT_FOUND if unknown)
        known = sorted(n for n in gym.registry if n.startswith("ferrogym/"))
        raise ValueError(f"{env!r} is not a registered Gymnasium env; ferrogym's are {known} "
                         "(ferrogym.register_server_envs(client) adds a server's others)")
    spec = gym.registry[env]
    vep = spec.vector_entry_point
    if vep not in ("ferrogym.registration:make_vector", "ferrogym.vector:RemoteVectorEnv") and vep is not RemoteVectorEnv:
        raise ValueError(f"{env!r} is not a ferrogym env (its vector entry point is {vep!r})")
    return spec.kwargs["env_id"]


#: `addresses` meaning "in each runner's own process" (no server).
LOCAL = "local"


def _check_addresses(addresses: Union[str, Sequence[str]]) -> list[str]:
    if addresses == LOCAL or (not isinstance(addresses, str) and list(addresses) == [LOCAL]):
        return [LOCAL]
    if isinstance(addresses, str):
        addresses = [a.strip() for a in addresses.split(",") if a.strip()]
    addresses = list(addresses)
    if not addresses:
        raise ValueError("addresses needs at least one ferrogym server address (host:port)")
    for a in addresses:
        if not isinstance(a, str) or not _ADDRESS.match(a):
            raise ValueError(f"a server address is host:port, got {a!r}")
    if len(set(addresses)) != len(addresses):
        raise ValueError(f"addresses has duplicates: {addresses}")
    return addresses


def start_address_index(worker_index: int, num_addresses: int) -> int:
    """Where env runner `worker_index` starts in the address list: remote runners 1, 2, ... go
    round robin from the first address; the local runner (index 0) takes the first."""
    if num_addresses < 1:
        raise ValueError("no addresses")
    return 0 if worker_index <= 0 else (worker_index - 1) % num_addresses


class RLlibVectorEnv(RemoteVectorEnv):
    """A `RemoteVectorEnv` for RLlib: next-step autoreset only, server loss raised as
    `StepFailedRecreateEnvError`, ended episodes keyed in `infos["ferrogym_episode"]`.

    `address`, `token`, `root_certificates` and the env's config fields are as in
    `RemoteVectorEnv`; `rpc_timeout_s` bounds every call (None: no bound), so that a server that
    hangs counts as gone too. `failed` is True once a call found the server gone."""

    def __init__(self, env_id: str, num_envs: int, address: str, token: Optional[str] = None,
                 root_certificates: Optional[bytes] = None, rpc_timeout_s: Optional[float] = 60.0,
                 threads: int = 0, autoreset_mode: str = "next-step", **config: Any):
        if str(autoreset_mode).lower().replace("_", "-") != "next-step":
            raise ValueError("RLlib's SingleAgentEnvRunner assumes next-step autoreset; "
                             f"autoreset_mode={autoreset_mode!r} cannot be used with ferrogym.rllib")
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        self.address = address
        self.failed = False
        client = Client(address, token=token, root_certificates=root_certificates, timeout=rpc_timeout_s)
        try:
            super().__init__(env_id, num_envs=num_envs, client=client, autoreset_mode="next-step",
                             threads=threads, **config)
        except BaseException:
            client.close()
            raise
        self._own_client = True  # built here: close() closes it
        if self.session.autoreset != "next-step":
            got = self.session.autoreset
            self.close()
            raise RuntimeError(f"server {address} answered autoreset {got!r} for a next-step session")
        self.session_id = self.session.id
        self._episode_count = np.zeros(num_envs, dtype=np.int64)

    def ledger(self) -> dict[str, Any]:
        """Where this env ran and what it saw: address, session id, episodes ended per env (the
        ledger keys it gave out are N = 0 .. count - 1 for each env) and whether it failed."""
        return {"address": self.address, "session_id": self.session_id,
                "episodes_ended": [int(n) for n in self._episode_count], "failed": self.failed}

    def _gone(self, e: ServerError, what: str) -> StepFailedRecreateEnvError:
        self.failed = True
        return StepFailedRecreateEnvError(f"ferrogym server {self.address} is gone ({what}: {e})")

    def reset(self, *, seed=None, options=None):
        """As `RemoteVectorEnv.reset`; a gone server raises `StepFailedRecreateEnvError`."""
        try:
            obs, infos = super().reset(seed=seed, options=options)
        except ServerError as e:
            if e.code in RECREATE_CODES:
                raise self._gone(e, "reset") from e
            raise
        return obs, infos

    def step(self, actions):
        """As `RemoteVectorEnv.step`, plus `infos["ferrogym_episode"]` (masked) for the envs whose
        episode ended; a gone server raises `StepFailedRecreateEnvError`."""
        try:
            obs, rew, term, trunc, infos = super().step(actions)
        except ServerError as e:
            if e.code in RECREATE_CODES:
                raise self._gone(e, "step") from e
            raise
        _key_ended_episodes(self, term | trunc, infos)
        return obs, rew, term, trunc, infos

    def close_extras(self, **kwargs):
        """Closes the session and channel; a server that is gone has nothing left to close."""
        try:
            super().close_extras(**kwargs)
        except ServerError as e:
            if e.code not in RECREATE_CODES:
                raise
            self.session = None
            if self.client is not None:
                self.client.close()
                self.client = None


def _key_ended_episodes(env, done: np.ndarray, infos: dict) -> None:
    """Adds `infos["ferrogym_episode"]` (masked) for the rows whose episode ended."""
    if done.any():
        keys = np.full(env.num_envs, "", dtype=object)
        for i in np.flatnonzero(done):
            keys[i] = f"{env.address}|{env.session_id}|{i}|{env._episode_count[i]}"
            env._episode_count[i] += 1
        infos[EPISODE_INFO_KEY] = keys
        infos["_" + EPISODE_INFO_KEY] = done.copy()


class RLlibLocalVectorEnv(LocalVectorEnv):
    """`configure(..., addresses="local")`'s env: a `LocalVectorEnv` in the runner's process,
    next-step autoreset, fresh arrays every step (RLlib keeps observations in its episodes), and
    ended episodes keyed as `RLlibVectorEnv`'s are, with address "local"."""

    _instances = 0

    def __init__(self, env_id: str, num_envs: int, threads: int = 0, autoreset_mode: str = "next-step",
                 **config: Any):
        if str(autoreset_mode).lower().replace("_", "-") != "next-step":
            raise ValueError("RLlib's SingleAgentEnvRunner assumes next-step autoreset; "
                             f"autoreset_mode={autoreset_mode!r} cannot be used with ferrogym.rllib")
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        super().__init__(env_id, num_envs, num_threads=threads, autoreset_mode="next-step", copy=True, **config)
        RLlibLocalVectorEnv._instances += 1
        self.address = LOCAL
        self.session_id = f"{os.getpid()}-{RLlibLocalVectorEnv._instances}"
        self.failed = False
        self._episode_count = np.zeros(num_envs, dtype=np.int64)

    def ledger(self) -> dict[str, Any]:
        """As `RLlibVectorEnv.ledger` (address "local", the session id names the process)."""
        return {"address": self.address, "session_id": self.session_id,
                "episodes_ended": [int(n) for n in self._episode_count], "failed": False}

    def step(self, actions):
        obs, rew, term, trunc, infos = super().step(actions)
        _key_ended_episodes(self, term | trunc, infos)
        return obs, rew, term, trunc, infos


class FerrogymEnvCreator:
    """The RLlib env creator that `configure` registers with Tune's registry and names in
    `config.environment(env=NAME)`.

    Called by `FerrogymEnvRunner.make_env` through RLlib with the env config plus `num_envs`; it
    builds an `RLlibVectorEnv` on this runner's address: at first the runner's round-robin start
    (`start_address_index`), after a failure the next address in the list. An address whose
    CreateSession answers UNAVAILABLE or DEADLINE_EXCEEDED is skipped; when none accepts, it
    raises ConnectionError naming each address's answer."""

    def __init__(self, env_id: str, addresses: Sequence[str], token: Optional[str] = None,
                 root_certificates: Optional[bytes] = None, rpc_timeout_s: Optional[float] = 60.0,
                 threads: int = 0):
        self.env_id = server_env_id(env_id)
        self.addresses = _check_addresses(addresses)
        if root_certificates is not None and not isinstance(root_certificates, (bytes, bytearray)):
            raise TypeError("root_certificates is the PEM file's bytes (open(path, 'rb').read())")
        if rpc_timeout_s is not None and not rpc_timeout_s > 0:
            raise ValueError(f"rpc_timeout_s must be > 0 or None, got {rpc_timeout_s!r}")
        if not isinstance(threads, int) or threads < 0:
            raise ValueError(f"threads must be an int >= 0 (0: the server's choice), got {threads!r}")
        self.token = token
        self.root_certificates = None if root_certificates is None else bytes(root_certificates)
        self.rpc_timeout_s = rpc_timeout_s
        self.threads = threads

    def __repr__(self) -> str:  # no token in logs
        return f"FerrogymEnvCreator({self.env_id!r}, addresses={self.addresses})"

    def first_index(self, runner: Mapping[str, Any]) -> int:
        """The address index to try first for the runner described by `runner` (the hint
        FerrogymEnvRunner passes: worker_index, and the previous env's address and failure)."""
        prev = runner.get("previous_address")
        if prev in self.addresses:
            i = self.addresses.index(prev)
            return (i + 1) % len(self.addresses) if runner.get("previous_failed") else i
        return start_address_index(int(runner.get("worker_index") or 0), len(self.addresses))

    def __call__(self, env_config: Mapping[str, Any]) -> Union[RLlibVectorEnv, "RLlibLocalVectorEnv"]:
        config = dict(env_config)
        runner = config.pop(_RUNNER_KEY, None)
        if runner is None:
            raise ValueError("ferrogym's RLlib env creator needs its env runner: build the config with "
                             "ferrogym.rllib.configure(...) (env_runner_cls=FerrogymEnvRunner)")
        if "num_envs" not in config:
            raise ValueError("RLlib called the single-env entry point: set "
                             "gym_env_vectorize_mode='vector_entry_point' (configure does)")
        num_envs = config.pop("num_envs")
        for k in _CONNECTION_KEYS:
            if k in config:
                raise ValueError(f"env_config[{k!r}] is a connection setting: pass it to configure()")
        if self.addresses == [LOCAL]:
            return RLlibLocalVectorEnv(self.env_id, num_envs, threads=self.threads, **config)
        start = self.first_index(runner)
        errors = []
        for k in range(len(self.addresses)):
            address = self.addresses[(start + k) % len(self.addresses)]
            try:
                return RLlibVectorEnv(self.env_id, num_envs, address, token=self.token,
                                      root_certificates=self.root_certificates,
                                      rpc_timeout_s=self.rpc_timeout_s, threads=self.threads, **config)
            except ServerError as e:
                if e.code not in RECREATE_CODES:
                    raise
                errors.append(f"{address}: {e}")
                _log.warning("ferrogym server %s did not take the session (%s); trying the next address", address, e)
        raise ConnectionError("no ferrogym server accepts a session: " + "; ".join(errors))


class FerrogymEnvRunner(SingleAgentEnvRunner):
    """`SingleAgentEnvRunner` that tells the env creator which runner it is and where its last
    env was (RLlib passes the vector entry point a plain dict without the worker index), and
    keeps the ledger of the envs it retired (`env_ledgers()`)."""

    def make_env(self) -> None:
        """Builds (or rebuilds, after a failure) this runner's env through RLlib's make_env."""
        if not hasattr(self, "_ferrogym_env_config"):
            self._ferrogym_env_config = dict(self.config.env_config or {})
            self._ferrogym_retired: list[dict[str, Any]] = []
        prev = self.env.unwrapped if self.env is not None else None
        if isinstance(prev, (RLlibVectorEnv, RLlibLocalVectorEnv)):
            self._ferrogym_retired.append(prev.ledger())
        hint = {
            "worker_index": self.worker_index,
            "previous_address": getattr(prev, "address", None),
            "previous_failed": bool(getattr(prev, "failed", False)),
        }
        self.config.env_config = {**self._ferrogym_env_config, _RUNNER_KEY: hint}
        super().make_env()

    def env_ledgers(self) -> list[dict[str, Any]]:
        """`RLlibVectorEnv.ledger()` of every env this runner made, oldest first (the last one
        is the current env)."""
        envs = list(getattr(self, "_ferrogym_retired", []))
        env = self.env.unwrapped if self.env is not None else None
        if isinstance(env, (RLlibVectorEnv, RLlibLocalVectorEnv)):
            envs.append(env.ledger())
        return envs

    @property
    def server_address(self) -> Optional[str]:
        """The address this runner's env steps on (None without an env)."""
        return getattr(self.env.unwrapped, "address", None) if self.env is not None else None


def log_episode_keys(*, episode, metrics_logger, **kwargs) -> None:
    """`on_episode_end` callback: logs the ended episode's ledger key (item series
    `("ferrogym", "episodes")`) and one more episode for its server
    (`("ferrogym", "episodes_per_server", ADDRESS)`, lifetime sum)."""
    info = episode.get_infos(-1)
    key = info.get(EPISODE_INFO_KEY) if isinstance(info, dict) else None
    if not key:
        return
    metrics_logger.log_value(("ferrogym", "episodes"), key, reduce="item_series")
    metrics_logger.log_value(("ferrogym", "episodes_per_server", key.split("|", 1)[0]), 1,
                             reduce="lifetime_sum")


def configure(config: AlgorithmConfig, env: str, addresses: Union[str, Sequence[str]], *,
              num_env_runners: int = 1, num_envs_per_env_runner: int = 8,
              token: Optional[str] = None, root_certificates: Optional[bytes] = None,
              env_config: Optional[Mapping[str, Any]] = None, rpc_timeout_s: Optional[float] = 60.0,
              threads: int = 0, episode_ledger: bool = True) -> AlgorithmConfig:
    """Points an RLlib `AlgorithmConfig` of the new API stack (PPO is the one tested; other
    single-agent algorithms sample through the same env runners) at ferrogym servers and returns
    it.

    `env`: a ferrogym Gymnasium name ("ferrogym/PandaReach-v0") or server env id; `addresses`: the
    servers (host:port, a list or a comma-separated string), or "local" to step in each runner's
    own process; `num_env_runners` runners of
    `num_envs_per_env_runner` envs each (one session per runner), spread round robin by worker
    index; `token` and `root_certificates` (PEM bytes: TLS) for every server; `env_config`: the
    env's config fields (e.g. {"task": "task1"}); `rpc_timeout_s` bounds each server call;
    `threads`: simulation threads per session (0: the server's choice). See the module
    docstring for what is set and why. Bad input raises ValueError/TypeError here, not in a
    remote runner."""
    if not isinstance(config, AlgorithmConfig):
        raise TypeError(f"config must be an RLlib AlgorithmConfig (e.g. PPOConfig()), got {type(config).__name__}")
    if not config.enable_env_runner_and_connector_v2:
        raise ValueError("ferrogym.rllib needs RLlib's new API stack (EnvRunners and ConnectorV2); "
                         "this config has api_stack(enable_env_runner_and_connector_v2=False)")
    if config.is_multi_agent:
        raise ValueError("ferrogym.rllib runs single-agent configs; this one has policies (multi-agent)")
    if not isinstance(num_env_runners, int) or num_env_runners < 0:
        raise ValueError(f"num_env_runners must be an int >= 0, got {num_env_runners!r}")
    if not isinstance(num_envs_per_env_runner, int) or num_envs_per_env_runner < 1:
        raise ValueError(f"num_envs_per_env_runner must be an int >= 1, got {num_envs_per_env_runner!r}")
    env_config = dict(env_config or {})
    for k in _CONNECTION_KEYS:
        if k in env_config:
            raise ValueError(f"env_config[{k!r}] is a connection setting: pass it to configure() itself")
    mode = env_config.get("autoreset_mode", "next-step")
    if str(mode).lower().replace("_", "-") != "next-step":
        raise ValueError("RLlib's SingleAgentEnvRunner assumes next-step autoreset; "
                         f"env_config autoreset_mode={mode!r} cannot be used")
    env_config.pop("autoreset_mode", None)
    creator = FerrogymEnvCreator(env, addresses, token=token, root_certificates=root_certificates,
                                 rpc_timeout_s=rpc_timeout_s, threads=threads)
    # RLlib's Algorithm takes an env name or class, not a creator object: register the creator
    # under a name of its own (Tune's registry reaches every runner of the cluster). The name
    # changes with the settings, so two configs of one job do not overwrite each other.
    digest = hashlib.sha256(repr((creator.env_id, creator.addresses, token, creator.root_certificates,
                                  rpc_timeout_s, threads)).encode()).hexdigest()[:12]
    name = f"{gym_name(creator.env_id)}@rllib-{digest}"
    register_env(name, creator)
    config = config.environment(env=name, env_config=env_config)
    config = config.env_runners(
        env_runner_cls=FerrogymEnvRunner,
        num_env_runners=num_env_runners,
        num_envs_per_env_runner=num_envs_per_env_runner,
        gym_env_vectorize_mode="vector_entry_point",
    )
    config = config.fault_tolerance(restart_failed_sub_environments=True, restart_failed_env_runners=True)
    if episode_ledger:
        existing = config.callbacks_on_episode_end
        existing = [] if existing is None else (list(existing) if isinstance(existing, (list, tuple)) else [existing])
        if log_episode_keys not in existing:
            config = config.callbacks(on_episode_end=existing + [log_episode_keys])
    return config


def ppo_config(env: str, addresses: Union[str, Sequence[str]], **kwargs: Any) -> AlgorithmConfig:
    """`configure(PPOConfig(), env, addresses, **kwargs)`: PPO on the new API stack (RLlib's
    defaults otherwise; set `.training(...)` on the result)."""
    from ray.rllib.algorithms.ppo import PPOConfig

    return configure(PPOConfig(), env, addresses, **kwargs)
