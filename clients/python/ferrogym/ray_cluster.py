"""A Ray cluster of several node processes on this machine, every one bound to 127.0.0.1 only:
for tests, examples and one-machine runs of ferrogym.rllib (a real cluster is started with
`ray start` on each machine; see the README's Ray section).

    with LocalRayCluster(num_nodes=2) as cluster:
        cluster.connect()              # ray.init(address=cluster.address), on loopback
"""
from __future__ import annotations

import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from typing import Any, Mapping, Optional

__all__ = ["LocalRayCluster"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# Ray turns a node or bootstrap address of 127.0.0.1 into this machine's network address
# (services.resolve_ip_for_localhost), so that other machines can reach it, and finds that
# address by routing towards a public one (get_node_ip_address). A loopback-only cluster must
# do neither: the nodes run the real `ray start` with both answering 127.0.0.1.
_NODE_LAUNCHER = """
import sys
import ray._private.services as services
services.resolve_ip_for_localhost = lambda host: host
services.get_node_ip_address = lambda address=None: "127.0.0.1"
from ray.scripts.scripts import main
sys.argv = ["ray"] + sys.argv[1:]
main()
"""


def _session_members(sessions: set[int]) -> list[int]:
    """Live (not zombie) processes whose session id is in `sessions` (Linux /proc)."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                stat = f.read()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()  # after "pid (comm)": state ppid pgrp session
        if fields[0] != "Z" and int(fields[3]) in sessions:
            found.append(int(entry))
    return found


class LocalRayCluster:
    """A Ray cluster of `num_nodes` node processes on this machine, bound to loopback only.

    A head and `num_nodes - 1` more nodes, each the real `ray start --block` with
    `--node-ip-address 127.0.0.1` (and 127.0.0.1 kept as it is: Ray would otherwise swap it for
    the machine's network address), `cpus_per_node` CPUs, an object store of
    `object_store_bytes`, no dashboard, no usage stats, Ray's token authentication with a fresh
    token, its own temp dir and ports. Each node runs in its own process group, which `stop()`
    ends (SIGTERM, then SIGKILL): other Ray processes of the machine are never touched.

        with LocalRayCluster(num_nodes=2) as cluster:
            cluster.connect()              # ray.init(address=cluster.address), on loopback
            ...

    `env` adds environment variables to the nodes (their workers inherit them)."""

    def __init__(self, num_nodes: int = 2, cpus_per_node: int = 1,
                 object_store_bytes: int = 80 * 1024 * 1024, env: Optional[Mapping[str, str]] = None,
                 start_timeout_s: float = 180.0):
        if not isinstance(num_nodes, int) or num_nodes < 1:
            raise ValueError(f"num_nodes must be an int >= 1, got {num_nodes!r}")
        if not isinstance(cpus_per_node, int) or cpus_per_node < 1:
            raise ValueError(f"cpus_per_node must be an int >= 1, got {cpus_per_node!r}")
        self.num_nodes = num_nodes
        self.cpus_per_node = cpus_per_node
        self.object_store_bytes = int(object_store_bytes)
        self.start_timeout_s = start_timeout_s
        self.extra_env = dict(env or {})
        self.address = ""
        self.temp_dir = ""
        self.procs: list[subprocess.Popen] = []
        self.logs: list[str] = []
        self._saved: Optional[tuple] = None

    @property
    def token_path(self) -> str:
        """The file holding this cluster's Ray auth token (RAY_AUTH_TOKEN_PATH of its processes)."""
        return os.path.join(self.temp_dir, "auth_token")

    def _env(self) -> dict[str, str]:
        return {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token",
                "RAY_AUTH_TOKEN_PATH": self.token_path, **self.extra_env}

    def _node_args(self) -> list[str]:
        return [
            "--block", "--node-ip-address", "127.0.0.1", "--num-cpus", str(self.cpus_per_node),
            "--num-gpus", "0", "--object-store-memory", str(self.object_store_bytes),
            "--disable-usage-stats", "--node-manager-port", str(_free_port()),
            "--object-manager-port", str(_free_port()), "--metrics-export-port", str(_free_port()),
            "--dashboard-agent-listen-port", str(_free_port()),
            "--dashboard-agent-grpc-port", str(_free_port()),
            "--runtime-env-agent-port", str(_free_port()),
        ]

    def _spawn(self, args: list[str], name: str) -> None:
        log = os.path.join(self.temp_dir, f"{name}.log")
        self.logs.append(log)
        with open(log, "w") as out:
            self.procs.append(subprocess.Popen([sys.executable, "-c", _NODE_LAUNCHER, "start", *args],
                                               stdout=out, stderr=subprocess.STDOUT, env=self._env(),
                                               stdin=subprocess.DEVNULL, start_new_session=True))

    def _alive_nodes(self) -> int:
        # `ray status` (through the same launcher: loopback kept) lists the active nodes.
        r = subprocess.run([sys.executable, "-c", _NODE_LAUNCHER, "status", "--address", self.address],
                           capture_output=True, text=True, env=self._env(), timeout=60)
        if r.returncode != 0:
            raise RuntimeError(r.stderr.strip()[-500:] or r.stdout.strip()[-500:])
        active = r.stdout.split("Active:", 1)[-1].split("Pending:", 1)[0]
        return len(re.findall(r"^\s*\d+ node_[0-9a-f]+", active, flags=re.M))

    def _wait_nodes(self, n: int) -> None:
        deadline = time.monotonic() + self.start_timeout_s
        last = ""
        while time.monotonic() < deadline:
            for p, log in zip(self.procs, self.logs):
                if p.poll() is not None:
                    with open(log) as f:
                        raise RuntimeError(f"ray start exited with {p.returncode}: {f.read()[-3000:]}")
            try:
                if self._alive_nodes() >= n:
                    return
            except Exception as e:  # the GCS is not up yet
                last = str(e)
            time.sleep(1.0)
        raise TimeoutError(f"the Ray cluster did not reach {n} nodes in {self.start_timeout_s} s ({last})")

    def start(self) -> "LocalRayCluster":
        """Starts the head, then the other nodes; returns once the GCS lists them all alive."""
        # Ray's socket paths must stay short (AF_UNIX: 107 bytes): a short temp dir.
        self.temp_dir = tempfile.mkdtemp(prefix="fgray-", dir="/tmp")
        fd = os.open(self.token_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(secrets.token_hex(32))
        port = _free_port()
        self.address = f"127.0.0.1:{port}"
        try:
            self._spawn(["--head", "--port", str(port), "--include-dashboard", "false",
                         "--dashboard-host", "127.0.0.1", "--ray-client-server-port", str(_free_port()),
                         "--temp-dir", self.temp_dir, *self._node_args()], "head")
            self._wait_nodes(1)
            for k in range(1, self.num_nodes):
                self._spawn(["--address", self.address, *self._node_args()], f"node{k}")
            self._wait_nodes(self.num_nodes)
        except BaseException:
            self.stop()
            raise
        return self

    _DRIVER_ENV = ("RAY_AUTH_TOKEN_PATH", "RAY_AUTH_MODE", "RAY_USAGE_STATS_ENABLED")

    def connect(self, **init_kwargs: Any):
        """`ray.init(address=self.address, **init_kwargs)` from this process, on loopback (the
        same two address look-ups answering 127.0.0.1, this cluster's token, no usage stats),
        until `stop()`, which puts this process's settings back."""
        import ray
        import ray._private.services as services

        if self._saved is None:
            self._saved = (services.resolve_ip_for_localhost, services.get_node_ip_address,
                           {k: os.environ.get(k) for k in self._DRIVER_ENV})
        services.resolve_ip_for_localhost = lambda host: host
        services.get_node_ip_address = lambda address=None: "127.0.0.1"
        os.environ.update({"RAY_AUTH_TOKEN_PATH": self.token_path, "RAY_AUTH_MODE": "token",
                           "RAY_USAGE_STATS_ENABLED": "0"})
        init_kwargs.setdefault("logging_level", "warning")
        return ray.init(address=self.address, **init_kwargs)

    def stop(self) -> None:
        """Disconnects this process (if `connect`ed) and ends every node's process group
        (SIGTERM, up to 10 s, then SIGKILL of whatever is left of the nodes' sessions), newest
        node first; removes the temp dir."""
        if self._saved is not None:
            import ray
            import ray._private.services as services

            ray.shutdown()
            services.resolve_ip_for_localhost, services.get_node_ip_address, saved_env = self._saved
            for k, v in saved_env.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
            self._saved = None
        # Each node's launcher leads its own session; Ray's workers move to process groups of
        # their own but stay in it. SIGTERM the groups, then SIGKILL whatever of the sessions is left.
        sessions = {p.pid for p in self.procs}
        for p in reversed(self.procs):
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 10.0
        for p in reversed(self.procs):
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        for _ in range(3):
            left = _session_members(sessions)
            if not left:
                break
            for pid in left:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.2)
        for p in self.procs:
            if p.poll() is None:
                p.wait()
        self.procs = []
        if self.temp_dir:
            shutil.rmtree(self.temp_dir, ignore_errors=True)

    def __enter__(self) -> "LocalRayCluster":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
