"""`Client`: server info, env list with specs, sessions (the records they return are in
`records`), env state snapshots (`Session.get_state`/`set_state`). Server errors become
`ServerError` exceptions that keep the gRPC status code and message.

Two transports carry the calls, chosen by `Client(transport=...)`: "native", the Rust gRPC
client (tonic) inside the `ferrogym._native` extension, or "grpcio". The default, "auto", takes
the native one where the extension is installed, the address is host:port and the channel is
plaintext; grpcio otherwise (a `unix:` or `dns:` target, TLS, or no extension). Both send the same protobuf messages, built and
decoded here; they differ in what a call costs (see the Python client's README)."""
from __future__ import annotations

import json
import os
import re
import weakref
from typing import Optional, Sequence, Union

import grpc
import numpy as np

from . import tensors
from ._proto import ferrogym_pb2 as pb
from ._proto import ferrogym_pb2_grpc as pb_grpc
from .records import EnvInfo, ServerInfo, Spec, StepResult

DEFAULT_ADDRESS = "127.0.0.1:50051"
#: The port `ferrogym serve` listens on unless told otherwise, added to an address without one.
DEFAULT_PORT = 50051
# Seconds a session's close may take when the interpreter exits or the session is collected: a
# server that is gone must not hold the exit up.
_QUIET_CLOSE_TIMEOUT_S = 2.0


def with_port(address: str) -> str:
    """`address` with ferrogym's default port when it names none: "localhost" →
    "localhost:50051", "[::1]" and "::1" → "[::1]:50051" (gRPC would otherwise dial port 443).
    Addresses with a port, and gRPC target URIs ("unix:…", "dns:///…"), are kept as given."""
    a = address.strip()
    if not a or "://" in a or a.startswith(("unix:", "dns:", "ipv4:", "ipv6:")):
        return a
    if a.startswith("["):
        return a if re.fullmatch(r"\[[^\]]*\]:\d+", a) else f"{a}:{DEFAULT_PORT}"
    if a.count(":") > 1:  # a bare IPv6 address
        return f"[{a}]:{DEFAULT_PORT}"
    return a if ":" in a else f"{a}:{DEFAULT_PORT}"


def _close_quietly(client: "Client", session_id: str) -> None:
    """Closes a session left open (interpreter exit, garbage collection, `Client.close`),
    ignoring every error: the server may be gone, and it reclaims idle sessions anyway."""
    if client._closed:
        return
    try:
        client._rpc("CloseSession", pb.CloseSessionRequest(session_id=session_id), timeout=_QUIET_CLOSE_TIMEOUT_S)
    except Exception:  # noqa: BLE001 - best effort by design
        pass


#: gRPC status codes by number (the native transport reports the number).
_STATUS_CODES = {c.value[0]: c for c in grpc.StatusCode}
#: Reply message class of each method.
_REPLIES = {m.name: getattr(pb, m.output_type.name)
            for m in pb.DESCRIPTOR.services_by_name["FerroGym"].methods}
TRANSPORTS = ("auto", "native", "grpcio")


def _native_transport():
    """The extension's (NativeChannel, RpcError), or None where it is not installed."""
    try:
        from ._native import NativeChannel, RpcError
    except ImportError:
        return None
    return NativeChannel, RpcError


def native_transport_available() -> bool:
    """True where the extension carries the Rust gRPC client."""
    return _native_transport() is not None


def _plain_address(address: str) -> bool:
    """host:port (or [v6]:port), which the native transport dials; not a gRPC target URI."""
    return bool(re.fullmatch(r"(\[[^\]]*\]|[^:/\[\]]+):\d+", address))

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


class Session:
    """N envs on the server. Use as a context manager, or call close(); a session left open is
    closed when it is garbage-collected, when its Client is closed, and when the interpreter
    exits (so a script that forgets does not hold a server slot until the idle timeout)."""

    def __init__(self, client: "Client", resp: "pb.CreateSessionResponse"):
        self._client = client
        self.id = resp.session_id
        self.spec = Spec.from_proto(resp.spec)
        self.num_envs = resp.num_envs
        self.threads = resp.threads
        self.autoreset = {v: k for k, v in AUTORESET_MODES.items()}[resp.autoreset]
        self.cameras = list(resp.cameras)
        self.closed = False
        # The sync step's request, built once: a step only swaps the action bytes in (see
        # `step_all_raw`).
        self._step_request = pb.StepRequest(session_id=self.id)
        self._step_shape: tuple = ()
        # Runs at most once: on close(), garbage collection or interpreter exit.
        self._finalizer = weakref.finalize(self, _close_quietly, client, self.id)
        client._sessions.add(self)

    def reset(self, env_ids: Optional[Sequence[int]] = None,
              seed: Union[None, int, Sequence[int]] = None) -> StepResult:
        """Resets all envs, or `env_ids`, in one call. An int `seed` seeds env i with seed + i; a
        sequence gives each env reset exactly its own seed (one per env of `env_ids`, in that
        order, or one per env of the session); None continues each env's random stream."""
        req = pb.ResetRequest(session_id=self.id, env_ids=list(env_ids or []))
        if isinstance(seed, (int, np.integer)):
            req.seed = int(seed) % (1 << 64)
        elif seed is not None:
            req.seeds.extend(int(s) % (1 << 64) for s in seed)
            if not req.seeds:
                raise ValueError("a seed sequence needs one seed per env reset, got an empty one")
        return StepResult.from_proto(self._client._rpc("Reset", req).result)

    def step(self, actions, env_ids: Optional[Sequence[int]] = None, batch_size: Optional[int] = None) -> StepResult:
        """Steps all envs with actions [num_envs, *action_shape]; or, async (EnvPool-style), sends
        `env_ids` with actions [len(env_ids), *action_shape] and returns the first `batch_size`
        envs to finish, sent now or before (default len(env_ids); 0 sends only and returns at
        once: collect them later with `recv`)."""
        if env_ids is None and batch_size is None:
            return StepResult.from_proto(self.step_all_raw(actions))
        req = pb.StepRequest(session_id=self.id, actions=tensors.encode_f32(actions), env_ids=list(env_ids or []))
        if batch_size is not None:
            req.batch_size = batch_size
        return StepResult.from_proto(self._client._rpc("Step", req).result)

    def step_all_raw(self, actions: np.ndarray) -> "pb.StepResult":
        """A sync step of every env, answered with the reply's StepResult message undecoded (the
        hot path of `RemoteVectorEnv.step`, which decodes only the fields it returns). The
        request message is reused: only the action bytes change from call to call."""
        a = np.ascontiguousarray(actions, dtype="<f4")
        req = self._step_request
        if a.shape != self._step_shape:
            req.actions.dtype = pb.DTYPE_FLOAT32
            del req.actions.shape[:]
            req.actions.shape.extend(a.shape)
            self._step_shape = a.shape
        req.actions.data = a.tobytes()
        return self._client._rpc("Step", req).result

    def recv(self, batch_size: int) -> StepResult:
        """Receives the first `batch_size` (>= 1) envs to finish among those sent and not yet
        received, sending nothing (EnvPool's `recv`). More than are in flight is refused with
        INVALID_ARGUMENT, so whatever was sent can always be received."""
        req = pb.StepRequest(session_id=self.id, batch_size=batch_size)
        return StepResult.from_proto(self._client._rpc("Step", req).result)

    def get_state(self, env_ids: Optional[Sequence[int]] = None) -> list[bytes]:
        """Snapshots of all envs, or of `env_ids`: one opaque byte string per env, in that order.

        A snapshot holds the env's whole state (MuJoCo's, the env's own, the episode's return,
        length and end, the random stream's position); `set_state` restores it into any session of
        the same env id and config, also on another server process, and stepping the restored env
        with the same actions gives the same results bit for bit.
        """
        ids = [] if env_ids is None else [int(i) for i in env_ids]
        resp = self._client._rpc("GetState", pb.GetStateRequest(session_id=self.id, env_ids=ids))
        wanted = ids or list(range(self.num_envs))
        if list(resp.env_ids) != wanted:
            raise RuntimeError(f"server sent snapshots of envs {list(resp.env_ids)}, asked for {wanted}")
        return list(resp.snapshots)

    def set_state(self, snapshots: Sequence[bytes], env_ids: Optional[Sequence[int]] = None) -> StepResult:
        """Restores all envs, or `env_ids`, from `snapshots` (one per env, in that order, as
        `get_state` returned them) and returns the restored rows: observation, info, episode
        return and length as they were when saved.

        The server checks every snapshot before applying any: a truncated or corrupted one, one of
        another env id or config, or a count other than the number of envs is refused with
        `ServerError` code INVALID_ARGUMENT, and the session is left as it was.
        """
        if isinstance(snapshots, (bytes, bytearray, memoryview)):
            raise TypeError("snapshots is a sequence of byte strings, one per env (got one byte string)")
        ids = [] if env_ids is None else [int(i) for i in env_ids]
        req = pb.SetStateRequest(session_id=self.id, env_ids=ids,
                                 snapshots=[bytes(s) for s in snapshots])
        return StepResult.from_proto(self._client._rpc("SetState", req).result)

    def render(self, env_ids: Optional[Sequence[int]] = None, camera: str = "", width: int = 320,
               height: int = 240, depth: bool = False, markers: bool = True, shadows: bool = False):
        """Frames of all envs, or of `env_ids`, rendered on the server: uint8 [rows, height,
        width, 3] (top row first), or `(rgb, depth)` with `depth=True` (float32 [rows, height,
        width], metres from the camera plane). `camera` is one of `self.cameras` (default: the
        first). The server refuses a call whose frames would exceed its message cap
        (RESOURCE_EXHAUSTED) and answers FAILED_PRECONDITION when it has no EGL/OpenGL driver."""
        ids = [] if env_ids is None else [int(i) for i in env_ids]
        req = pb.RenderRequest(session_id=self.id, env_ids=ids, camera=camera, width=int(width),
                               height=int(height), depth=depth, no_markers=not markers, shadows=shadows)
        resp = self._client._rpc("Render", req)
        rgb = tensors.decode(resp.rgb)
        if depth:
            return rgb, tensors.decode(resp.depth)
        return rgb

    def close(self) -> None:
        """Frees the session on the server (idempotent; a server that cannot be reached has
        nothing to free, and is not an error)."""
        if not self.closed:
            self.closed = True
            self._finalizer.detach()
            if self._client._closed:
                return  # Client.close closed its sessions (this one too) before the channel
            try:
                self._client._rpc("CloseSession", pb.CloseSessionRequest(session_id=self.id))
            except ServerError as e:
                # Gone already (closed, reclaimed) or a server that is gone: nothing to free.
                if e.code not in (grpc.StatusCode.NOT_FOUND, grpc.StatusCode.UNAVAILABLE):
                    raise
            except ValueError:
                pass  # the channel itself is gone (interpreter teardown): nothing to close over

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Client:
    """A connection to a ferrogym server.

    `address` is host:port (default 127.0.0.1:50051; a host without a port gets 50051); `token`
    is sent as `authorization: Bearer TOKEN`; `root_certificates` (PEM bytes) switches to TLS.
    A server that cannot be reached answers every call with `ServerError` UNAVAILABLE, whose
    message asks whether `ferrogym serve` runs there. `transport` is "auto" (default), "native"
    or "grpcio" (see the module docs; "auto" defers to $FERROGYM_TRANSPORT where it is set);
    `self.transport` says which one carries the calls.
    """

    def __init__(self, address: str = DEFAULT_ADDRESS, token: Optional[str] = None,
                 root_certificates: Optional[bytes] = None, timeout: Optional[float] = None,
                 transport: str = "auto"):
        if transport == "auto":
            transport = os.environ.get("FERROGYM_TRANSPORT", "auto") or "auto"
        if transport not in TRANSPORTS:
            raise ValueError(f"transport (or $FERROGYM_TRANSPORT) must be one of {TRANSPORTS}, got {transport!r}")
        self.address = address = with_port(address)
        self.timeout = timeout
        self._closed = False
        self._sessions: "weakref.WeakSet[Session]" = weakref.WeakSet()
        native = _native_transport() if transport != "grpcio" else None
        if transport == "native" and (native is None or not _plain_address(address)):
            raise ValueError("transport='native' needs the ferrogym._native extension (scripts/setup.sh builds it) "
                             f"and a host:port address, got {address!r}")
        self._native = self._channel = self._stub = None
        # TLS stays on grpcio unless asked: rustls refuses what BoringSSL takes, e.g. a self-signed
        # certificate that is its own CA (openssl req -x509's default).
        if transport == "auto" and root_certificates is not None:
            native = None
        if native is not None and _plain_address(address):
            channel_class, self._native_error = native
            self._native = channel_class(address, token=token, root_certificates=root_certificates)
            self.transport = "native"
        else:
            options = [("grpc.max_receive_message_length", 256 << 20), ("grpc.max_send_message_length", 256 << 20)]
            if root_certificates is not None:
                creds = grpc.ssl_channel_credentials(root_certificates=root_certificates)
                self._channel = grpc.secure_channel(address, creds, options=options)
            else:
                self._channel = grpc.insecure_channel(address, options=options)
            self._stub = pb_grpc.FerroGymStub(self._channel)
            self.transport = "grpcio"
        self._metadata = (("authorization", f"Bearer {token}"),) if token else ()

    def _unavailable(self, details: str) -> str:
        # Whatever gRPC's words ("failed to connect", or "Socket closed" for a call that started
        # on a connection its server just dropped): the server is not there.
        return (f"{details} — is a ferrogym server running at {self.address}? Start one with "
                f"`ferrogym serve` (or `bash scripts/run.sh`), or pass its address.")

    def _rpc(self, name: str, request, timeout: Optional[float] = None):
        timeout = self.timeout if timeout is None else timeout
        if self._native is not None:
            try:
                reply = self._native.call(name, request.SerializeToString(), timeout)
            except self._native_error as e:
                code = _STATUS_CODES.get(e.args[0], grpc.StatusCode.UNKNOWN)
                details = e.args[1]
                raise ServerError(code, self._unavailable(details) if code == grpc.StatusCode.UNAVAILABLE
                                  else details) from None
            return _REPLIES[name].FromString(reply)
        if self._stub is None:
            raise ValueError("this client is closed")
        fn = getattr(self._stub, name)
        try:
            return fn(request, metadata=self._metadata, timeout=timeout)
        except grpc.RpcError as e:
            details = e.details() or ""
            if e.code() == grpc.StatusCode.UNAVAILABLE:
                details = self._unavailable(details)
            raise ServerError(e.code(), details) from None

    def server_info(self) -> ServerInfo:
        """Versions, capabilities, limits and current usage."""
        return ServerInfo.from_proto(self._rpc("GetServerInfo", pb.GetServerInfoRequest()))

    def list_envs(self) -> list[EnvInfo]:
        """The registered envs with config schemas and default specs."""
        return [EnvInfo.from_proto(e) for e in self._rpc("ListEnvs", pb.ListEnvsRequest()).envs]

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
        """Closes the sessions of this client still open (without waiting long for a server that
        is gone), then the channel (idempotent)."""
        if self._closed:
            return
        for session in list(self._sessions):
            if not session.closed:
                session.closed = True
                session._finalizer()
        self._closed = True
        if self._channel is not None:
            self._channel.close()
        # The native channel's connection ends when the object goes.
        self._native = None

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
