"""Issue 34's report: ferrogym tried as a hostile or careless client would, case by case, against a
real server (and a second one with a token and the live viewer, the Python client and the CLI),
with what each case returns now.

    .venv/bin/python tools/reliability_cases.py [--out results/reliability] [--binary PATH]

Each case sends one malformed, out-of-range or unlucky request and names the answer it expects:
a gRPC status code (over the raw stubs, so the client's own checks do not hide the server's), a
Python exception type (through ferrogym's client), or a CLI exit with a message. The table lists
every case with what came back (code and the start of the message), and whether the server was
still serving another client's session afterwards (it steps a bystander session after every
case). Writes OUT/cases.md and OUT/cases.json; exits 1 when a case got other than it expects or
the bystander stopped answering. tests/python/test_reliability_cases.py runs it.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import subprocess
import sys
import tempfile

import grpc
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "clients/python"))
import ferrogym  # noqa: E402
from ferrogym._proto import ferrogym_pb2 as pb  # noqa: E402
from ferrogym._proto import ferrogym_pb2_grpc as rpc  # noqa: E402
from ferrogym.launch import find_binary  # noqa: E402
from ferrogym.tensors import encode_f32  # noqa: E402

C = grpc.StatusCode


def f32(a, shape=None):
    t = encode_f32(np.asarray(a, dtype=np.float32))
    if shape is not None:
        del t.shape[:]
        t.shape.extend(shape)
    return t


class Battery:
    def __init__(self, address: str, models: pathlib.Path):
        self.channel = grpc.insecure_channel(address)
        self.stub = rpc.FerroGymStub(self.channel)
        self.address = address
        self.models = models
        self.rows: list[dict] = []
        by = self.stub.CreateSession(pb.CreateSessionRequest(env_id="mjcf", num_envs=2))
        self.bystander = by.session_id
        self.stub.Reset(pb.ResetRequest(session_id=self.bystander, seed=0))

    def bystander_ok(self) -> bool:
        try:
            r = self.stub.Step(pb.StepRequest(session_id=self.bystander, actions=f32([[0.1], [0.2]])), timeout=60)
            return len(r.result.env_ids) == 2
        except grpc.RpcError:
            return False

    def session(self, env="mjcf", n=2, config="") -> str:
        s = self.stub.CreateSession(pb.CreateSessionRequest(env_id=env, num_envs=n, config_json=config))
        self.stub.Reset(pb.ResetRequest(session_id=s.session_id, seed=1))
        return s.session_id

    def record(self, group, case, expect, got, message):
        ok = got == expect
        alive = self.bystander_ok()
        self.rows.append({"group": group, "case": case, "expect": expect, "got": got,
                          "message": " ".join(str(message).split())[:160], "ok": ok, "server_alive": alive})

    def grpc(self, group, case, expect: C | None, call):
        """A raw call expected to end with `expect` (None: success)."""
        try:
            call()
            got, msg = "OK", ""
        except grpc.RpcError as e:
            got, msg = e.code().name, e.details()
        self.record(group, case, "OK" if expect is None else expect.name, got, msg)

    def py(self, group, case, expect: type[BaseException] | None, call):
        """A Python client call expected to raise `expect` (None: success)."""
        try:
            call()
            got, msg = "no error", ""
        except BaseException as e:  # noqa: BLE001 - the table reports whatever came back
            got, msg = type(e).__name__, e
        self.record(group, case, "no error" if expect is None else expect.__name__, got, msg)

    def cli(self, group, case, args: list[str], expect_text: str):
        r = subprocess.run([find_binary(), *args], cwd=ROOT, capture_output=True, text=True, timeout=300)
        text = (r.stderr + r.stdout).strip()
        got = f"exit {r.returncode}" + (", names it" if expect_text in text else "")
        self.record(group, case, f"exit 1, names it", got if r.returncode else "exit 0", text.splitlines()[-1:] or "")


def run(b: Battery) -> None:
    S = b.stub
    cs = lambda **kw: S.CreateSession(pb.CreateSessionRequest(**kw))  # noqa: E731
    # --- CreateSession -----------------------------------------------------------------------
    g = "CreateSession"
    b.grpc(g, "unknown env id", C.NOT_FOUND, lambda: cs(env_id="nope", num_envs=1))
    b.grpc(g, "env id with a path in it", C.NOT_FOUND, lambda: cs(env_id="../mjcf", num_envs=1))
    b.grpc(g, "num_envs 0", C.INVALID_ARGUMENT, lambda: cs(env_id="mjcf", num_envs=0))
    b.grpc(g, "num_envs 10^6 (over --max-envs-per-session)", C.RESOURCE_EXHAUSTED, lambda: cs(env_id="mjcf", num_envs=10**6))
    b.grpc(g, "num_envs 2^32−1", C.RESOURCE_EXHAUSTED, lambda: cs(env_id="mjcf", num_envs=2**32 - 1))
    b.grpc(g, "threads 10^6", C.RESOURCE_EXHAUSTED, lambda: cs(env_id="mjcf", num_envs=1, threads=10**6))
    b.grpc(g, "config not JSON", C.INVALID_ARGUMENT, lambda: cs(env_id="mjcf", num_envs=1, config_json="{nope"))
    b.grpc(g, "config a JSON array", C.INVALID_ARGUMENT, lambda: cs(env_id="mjcf", num_envs=1, config_json="[1]"))
    b.grpc(g, "unknown config key", C.INVALID_ARGUMENT, lambda: cs(env_id="mjcf", num_envs=1, config_json='{"nope": 1}'))
    b.grpc(g, "duplicate config key", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=1, config_json='{"frame_skip": 1, "frame_skip": 2}'))
    b.grpc(g, "config value of the wrong type", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=1, config_json='{"frame_skip": "five"}'))
    b.grpc(g, "frame_skip 0", C.INVALID_ARGUMENT, lambda: cs(env_id="mjcf", num_envs=1, config_json='{"frame_skip": 0}'))
    b.grpc(g, "reset_noise_scale NaN (as a string)", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=1, config_json='{"reset_noise_scale": "NaN"}'))
    b.grpc(g, "reset_noise_scale 1e400 (overflows f64)", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=1, config_json='{"reset_noise_scale": 1e400}'))
    b.grpc(g, "model outside the models dir (..)", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=1, config_json='{"model": "../Cargo.toml"}'))
    b.grpc(g, "model as an absolute path", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=1, config_json='{"model": "/etc/passwd"}'))
    b.grpc(g, "model file missing", C.NOT_FOUND, lambda: cs(env_id="mjcf", num_envs=1, config_json='{"model": "nope.xml"}'))
    b.grpc(g, "malformed MJCF", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=1, config_json='{"model": "hostile/malformed.xml"}'))
    b.grpc(g, "MJCF including a file outside the models dir", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=1, config_json='{"model": "hostile/include_escape.xml"}'))
    b.grpc(g, "MJCF with meshdir outside the models dir", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=1, config_json='{"model": "hostile/meshdir_escape.xml"}'))
    b.grpc(g, "MJCF asking 2^31 bytes of user data per env (compiled in the sandbox child)", C.INVALID_ARGUMENT,
           lambda: cs(env_id="mjcf", num_envs=4, config_json='{"model": "hostile/nuserdata.xml"}'))
    b.grpc(g, "MJCF with no actuator", None,
           lambda: S.CloseSession(pb.CloseSessionRequest(session_id=cs(
               env_id="mjcf", num_envs=1, config_json='{"model": "hostile/no_actuator.xml"}').session_id)))
    b.grpc(g, "panda-reach task 'task9'", C.INVALID_ARGUMENT,
           lambda: cs(env_id="panda-reach", num_envs=1, config_json='{"task": "task9"}'))
    b.grpc(g, "capsule-track stomach 'test-12' (there are 0–11)", C.INVALID_ARGUMENT,
           lambda: cs(env_id="capsule-track", num_envs=1, config_json='{"stomach": "test-12"}'))
    b.grpc(g, "capsule-track-v1 with version 0", C.INVALID_ARGUMENT,
           lambda: cs(env_id="capsule-track-v1", num_envs=1, config_json='{"version": 0}'))
    b.grpc(g, "capsule-track-v1 magnet over 0.15 A·m²/g", C.INVALID_ARGUMENT,
           lambda: cs(env_id="capsule-track-v1", num_envs=1, config_json='{"magnet_moment_am2": 5.0}'))
    b.grpc(g, "autoreset mode 99", C.INVALID_ARGUMENT, lambda: cs(env_id="mjcf", num_envs=1, autoreset=99))
    b.grpc(g, "1024 cart-poles (the default cap)", None,
           lambda: S.CloseSession(pb.CloseSessionRequest(session_id=cs(env_id="mjcf", num_envs=1024).session_id)))

    # --- Reset -------------------------------------------------------------------------------
    g = "Reset"
    sid = b.session()
    b.grpc(g, "unknown session id", C.NOT_FOUND, lambda: S.Reset(pb.ResetRequest(session_id="nope")))
    b.grpc(g, "empty session id", C.NOT_FOUND, lambda: S.Reset(pb.ResetRequest(session_id="")))
    b.grpc(g, "10 kB session id (echo is clipped)", C.NOT_FOUND, lambda: S.Reset(pb.ResetRequest(session_id="x" * 10_000)))
    b.grpc(g, "seed and seeds both", C.INVALID_ARGUMENT, lambda: S.Reset(pb.ResetRequest(session_id=sid, seed=1, seeds=[1, 2])))
    b.grpc(g, "seeds of the wrong length", C.INVALID_ARGUMENT, lambda: S.Reset(pb.ResetRequest(session_id=sid, seeds=[1, 2, 3])))
    b.grpc(g, "env id out of range", C.INVALID_ARGUMENT, lambda: S.Reset(pb.ResetRequest(session_id=sid, env_ids=[7])))
    b.grpc(g, "env id 2^32−1", C.INVALID_ARGUMENT, lambda: S.Reset(pb.ResetRequest(session_id=sid, env_ids=[2**32 - 1])))
    b.grpc(g, "duplicate env ids", C.INVALID_ARGUMENT, lambda: S.Reset(pb.ResetRequest(session_id=sid, env_ids=[0, 0])))
    b.grpc(g, "seed 2^64−1", None, lambda: S.Reset(pb.ResetRequest(session_id=sid, seed=2**64 - 1)))

    # --- Step --------------------------------------------------------------------------------
    g = "Step"
    st = lambda **kw: S.Step(pb.StepRequest(session_id=sid, **kw))  # noqa: E731
    b.grpc(g, "no actions tensor", C.INVALID_ARGUMENT, lambda: st())
    b.grpc(g, "actions of the wrong shape [2, 2]", C.INVALID_ARGUMENT, lambda: st(actions=f32([[0, 0], [0, 0]])))
    b.grpc(g, "actions [1, 1] for 2 envs", C.INVALID_ARGUMENT, lambda: st(actions=f32([[0.0]])))
    b.grpc(g, "flat actions [2]", C.INVALID_ARGUMENT, lambda: st(actions=f32([0.0, 0.0])))
    b.grpc(g, "shape says [2, 1], data holds 3 floats", C.INVALID_ARGUMENT, lambda: st(actions=f32([0, 0, 0], shape=[2, 1])))
    b.grpc(g, "shape [2^31, 2^31] (overflows)", C.INVALID_ARGUMENT, lambda: st(actions=f32([0, 0], shape=[2**31, 2**31])))
    b.grpc(g, "NaN action", C.INVALID_ARGUMENT, lambda: st(actions=f32([[math.nan], [0.0]])))
    b.grpc(g, "+Inf action", C.INVALID_ARGUMENT, lambda: st(actions=f32([[math.inf], [0.0]])))
    b.grpc(g, "float64 actions", C.INVALID_ARGUMENT,
           lambda: st(actions=pb.Tensor(shape=[2, 1], dtype=pb.DTYPE_FLOAT64, data=np.zeros(2).tobytes())))
    b.grpc(g, "uint8 actions", C.INVALID_ARGUMENT,
           lambda: st(actions=pb.Tensor(shape=[2, 1], dtype=pb.DTYPE_UINT8, data=bytes(2))))
    b.grpc(g, "dtype 42", C.INVALID_ARGUMENT, lambda: st(actions=pb.Tensor(shape=[2, 1], dtype=42, data=bytes(8))))
    b.grpc(g, "action 1e6 (out of range: clipped to the bounds)", None, lambda: st(actions=f32([[1e6], [-1e6]])))
    b.grpc(g, "batch_size 0 without env ids", C.INVALID_ARGUMENT, lambda: st(batch_size=0))
    b.grpc(g, "receive with nothing in flight", C.INVALID_ARGUMENT, lambda: st(batch_size=1))
    b.grpc(g, "async send to env 9", C.INVALID_ARGUMENT, lambda: st(actions=f32([[0.0]]), env_ids=[9]))
    b.grpc(g, "async send to the same env twice", C.INVALID_ARGUMENT, lambda: st(actions=f32([[0.0], [0.0]]), env_ids=[1, 1]))
    b.grpc(g, "batch_size over what is in flight", C.INVALID_ARGUMENT, lambda: st(actions=f32([[0.0]]), env_ids=[0], batch_size=2))
    b.grpc(g, "sync step with a send in flight", None,
           lambda: (st(actions=f32([[0.0]]), env_ids=[0], batch_size=0), st(batch_size=1)))
    b.grpc(g, "unknown session", C.NOT_FOUND, lambda: S.Step(pb.StepRequest(session_id="nope", actions=f32([[0.0]]))))
    b.grpc(g, "stream: a bad request ends the stream with its error", C.INVALID_ARGUMENT,
           lambda: list(S.StepStream(iter([pb.StepRequest(session_id=sid, actions=f32([[0.0]]))]))))
    b.grpc(g, "stream: unknown session", C.NOT_FOUND,
           lambda: list(S.StepStream(iter([pb.StepRequest(session_id="nope", actions=f32([[0.0]]))]))))

    # --- Snapshots, rendering, close -----------------------------------------------------------
    g = "State, Render, Close"
    b.grpc(g, "SetState with garbage bytes", C.INVALID_ARGUMENT,
           lambda: S.SetState(pb.SetStateRequest(session_id=sid, env_ids=[0], snapshots=[b"garbage"])))
    b.grpc(g, "SetState with a truncated snapshot", C.INVALID_ARGUMENT,
           lambda: S.SetState(pb.SetStateRequest(session_id=sid, env_ids=[0], snapshots=[
               S.GetState(pb.GetStateRequest(session_id=sid, env_ids=[0])).snapshots[0][:-9]])))
    pid = b.session("panda-reach", 1)
    b.grpc(g, "SetState with another env's snapshot", C.INVALID_ARGUMENT,
           lambda: S.SetState(pb.SetStateRequest(session_id=pid, env_ids=[0], snapshots=[
               S.GetState(pb.GetStateRequest(session_id=sid, env_ids=[0])).snapshots[0]])))
    b.grpc(g, "SetState: more snapshots than env ids", C.INVALID_ARGUMENT,
           lambda: S.SetState(pb.SetStateRequest(session_id=sid, env_ids=[0], snapshots=[b"a", b"b"])))
    b.grpc(g, "GetState env 5", C.INVALID_ARGUMENT, lambda: S.GetState(pb.GetStateRequest(session_id=sid, env_ids=[5])))
    b.grpc(g, "Render 100000×100000 (over the message cap)", C.RESOURCE_EXHAUSTED,
           lambda: S.Render(pb.RenderRequest(session_id=sid, width=100_000, height=100_000)))
    b.grpc(g, "Render an unknown camera", C.INVALID_ARGUMENT,
           lambda: S.Render(pb.RenderRequest(session_id=sid, camera="nope", width=64, height=64)))
    b.grpc(g, "Render 0×0 (the default size)", None, lambda: S.Render(pb.RenderRequest(session_id=sid, env_ids=[0])))
    b.grpc(g, "Close twice", C.NOT_FOUND,
           lambda: [S.CloseSession(pb.CloseSessionRequest(session_id=pid)) for _ in range(2)])
    b.grpc(g, "Close an unknown session", C.NOT_FOUND, lambda: S.CloseSession(pb.CloseSessionRequest(session_id="nope")))

    # --- Config ranges of the shipped envs ---------------------------------------------------------
    g = "Env configs"
    bad = [
        ("panda-reach", '{"dynamics": "mujoco-3"}', "panda-reach dynamics 'mujoco-3'"),
        ("panda-reach", '{"max_episode_steps": 0}', "panda-reach max_episode_steps 0"),
        ("panda-reach", '{"gravity_compensation": 7}', "panda-reach gravity_compensation 7"),
        ("servicer-sync", '{"nope": true}', "servicer-sync unknown key"),
        ("servicer-sync", '{"target_radius_m": -1}', "servicer-sync negative target radius"),
        ("capsule-track", '{"motion": "teleport"}', "capsule-track motion 'teleport'"),
        ("capsule-track", '{"localization": "gps"}', "capsule-track localization 'gps'"),
        ("capsule-track", '{"glass_friction": -0.1}', "capsule-track negative glass friction"),
        ("capsule-track-v1", '{"magnet_mass_g": 10}', "capsule-track-v1 magnet of 10 g"),
        ("mjcf", '{"frame_skip": 4294967296}', "mjcf frame_skip 2^32 (over u32)"),
        ("mjcf", '{"max_episode_steps": -1}', "mjcf max_episode_steps −1"),
        ("mjcf", '{"forward_body": "nope"}', "mjcf forward_body not in the model"),
    ]
    for env, config, case in bad:
        b.grpc(g, case, C.INVALID_ARGUMENT, lambda env=env, config=config: cs(env_id=env, num_envs=1, config_json=config))

    # --- The Python client ---------------------------------------------------------------------
    g = "Python client"
    c = ferrogym.Client(b.address)
    v = ferrogym.RemoteVectorEnv("mjcf", num_envs=4, address=b.address)
    v.reset(seed=0)
    b.py(g, "vector env: action (1, 4) for 4 envs of 1-dim actions", ValueError, lambda: v.step(np.zeros((1, 4))))
    b.py(g, "vector env: flat (4,) action", ValueError, lambda: v.step(np.zeros(4)))
    b.py(g, "vector env: NaN action (the server's check)", ferrogym.ServerError, lambda: v.step(np.full((4, 1), np.nan)))
    b.py(g, "vector env: right shape", None, lambda: v.step(np.zeros((4, 1))))
    v.close()
    b.py(g, "vector env: step after close", RuntimeError, lambda: v.step(np.zeros((4, 1))))
    e = ferrogym.RemoteEnv("mjcf", address=b.address)
    e.reset(seed=0)
    b.py(g, "env: action (1, 1) for one env", ValueError, lambda: e.step(np.zeros((1, 1))))
    e.close()
    b.py(g, "env: step after close", RuntimeError, lambda: e.step(np.zeros(1)))
    b.py(g, "unknown env id", ferrogym.ServerError, lambda: c.create_session("nope", 1))
    b.py(g, "unknown config key", ferrogym.ServerError, lambda: c.create_session("mjcf", 1, config={"nope": 1}))
    b.py(g, "no server at the address", ferrogym.ServerError,
         lambda: ferrogym.Client("127.0.0.1:1", timeout=5).server_info())
    c.close()

    # --- The command line ----------------------------------------------------------------------
    g = "CLI"
    b.cli(g, "eval of a folder that is not a run", ["eval", "models/policies/nope", "--episodes", "1"], "not a training run")
    b.cli(g, "train with another learner's field", ["train", "panda-reach", "--algo", "sac", "--hp", "clip_coef=0.1",
                                                    "--out", str(b.models.parent / "out-1")], "clip_coef")
    b.cli(g, "train with an unknown field", ["train", "panda-reach", "--hp", "nope=1", "--out", str(b.models.parent / "out-2")],
          "nope")
    b.cli(g, "study of a missing file", ["study", "studies/nope.toml", "--out", str(b.models.parent / "out-3")], "nope.toml")
    b.cli(g, "serve off loopback without a token", ["serve", "--addr", "0.0.0.0:0"], "token")
    b.cli(g, "check of a malformed model", ["check", str(b.models / "hostile/malformed.xml")], "malformed.xml")


def _free_port() -> int:
    import socket

    with socket.socket() as so:
        so.bind(("127.0.0.1", 0))
        return so.getsockname()[1]


HOSTILE = {
    "malformed.xml": "<mujoco><worldbody><body><geom type='sphere' size='0.1'/></worldbody></mujoco>",
    "include_escape.xml": "<mujoco><include file='../../etc/passwd'/></mujoco>",
    "meshdir_escape.xml": "<mujoco><compiler meshdir='/etc'/><worldbody/></mujoco>",
    "nuserdata.xml": "<mujoco><size nuserdata='268435456'/><worldbody><body><joint/><geom size='0.1'/></body>"
                     "</worldbody></mujoco>",
    "no_actuator.xml": "<mujoco><worldbody><body><joint/><geom size='0.1'/></body></worldbody></mujoco>",
}


def run_guarded(b: Battery, address: str, viewer: str, token: str) -> None:
    """A server with a token and the live viewer: who may call, and what the viewer answers."""
    import urllib.error
    import urllib.request

    g = "Token and viewer"
    ch = grpc.insecure_channel(address)
    S = rpc.FerroGymStub(ch)
    req = pb.CreateSessionRequest(env_id="mjcf", num_envs=1)
    b.grpc(g, "no token", C.UNAUTHENTICATED, lambda: S.CreateSession(req))
    b.grpc(g, "wrong token", C.UNAUTHENTICATED, lambda: S.CreateSession(req, metadata=[("authorization", "Bearer x")]))
    b.grpc(g, "token without 'Bearer'", C.UNAUTHENTICATED, lambda: S.CreateSession(req, metadata=[("authorization", token)]))
    good = [("authorization", f"Bearer {token}")]
    sid = S.CreateSession(req, metadata=good).session_id
    S.Reset(pb.ResetRequest(session_id=sid, seed=0), metadata=good)
    b.grpc(g, "the right token", None, lambda: S.Step(pb.StepRequest(session_id=sid, actions=f32([[0.0]])), metadata=good))

    def http(path: str) -> str:
        try:
            with urllib.request.urlopen(f"http://{viewer}{path}", timeout=30) as r:
                r.read(64)
                return f"HTTP {r.status}"
        except urllib.error.HTTPError as e:
            return f"HTTP {e.code}"

    def view(case, path, expect):
        got = http(path)
        b.record(g, case, expect, got, path.split("token=")[0])

    view("viewer without the token", "/api/sessions", "HTTP 401")
    view("viewer with the token", f"/api/sessions?token={token}", "HTTP 200")
    view("stream of an unknown session", f"/stream/nope?token={token}", "HTTP 404")
    view("stream of env 9 of a 1-env session", f"/stream/{sid}?env=9&token={token}", "HTTP 400")
    view("stream with an unknown camera", f"/stream/{sid}?camera=nope&token={token}", "HTTP 400")
    view("stream 100000 px wide", f"/stream/{sid}?width=100000&token={token}", "HTTP 400")
    ch.close()


def write_table(rows: list[dict], out: pathlib.Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "cases.json").write_text(json.dumps(rows, indent=1) + "\n")
    ok = sum(r["ok"] and r["server_alive"] for r in rows)
    lines = [
        "# Reliability cases (issue 34)",
        "",
        "Written by `.venv/bin/python tools/reliability_cases.py --out results/reliability` against a real",
        "`ferrogym serve` (release build), its Python client and its CLI. Each row: what was sent, the answer",
        "expected and the one that came back (with the start of its message), and whether another client's",
        "session still stepped afterwards.",
        "",
        f"**{ok} of {len(rows)} cases as expected, the server serving throughout.**",
        "",
        "| group | case | expected | got | bystander | message |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        mark = "" if r["ok"] else " ✗"
        msg = r["message"].replace("|", "\\|")
        lines.append(f"| {r['group']} | {r['case']} | {r['expect']} | {r['got']}{mark} | "
                     f"{'steps' if r['server_alive'] else '**gone**'} | {msg} |")
    (out / "cases.md").write_text("\n".join(lines) + "\n")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "results" / "reliability"))
    ap.add_argument("--binary", default=None, help="the ferrogym binary (default: FERROGYM_BIN or target/…)")
    args = ap.parse_args()
    if args.binary:
        os.environ["FERROGYM_BIN"] = args.binary
    with tempfile.TemporaryDirectory() as tmp:
        models = pathlib.Path(tmp) / "models"
        (models / "hostile").mkdir(parents=True)
        (models / "examples").mkdir()
        (models / "examples" / "cartpole.xml").write_text((ROOT / "models/examples/cartpole.xml").read_text())
        for name, xml in HOSTILE.items():
            (models / "hostile" / name).write_text(xml)
        with ferrogym.LocalServer("--models-dir", str(models)) as server:
            b = Battery(server.address, models)
            run(b)
            token = "reliability-cases-token"
            port = _free_port()
            with ferrogym.LocalServer("--models-dir", str(models), "--viewer", f"127.0.0.1:{port}",
                                      token=token) as guarded:
                run_guarded(b, guarded.address, f"127.0.0.1:{port}", token)
            alive = b.bystander_ok()
    write_table(b.rows, pathlib.Path(args.out))
    bad = [r for r in b.rows if not (r["ok"] and r["server_alive"])]
    for r in bad:
        print(f"UNEXPECTED {r['group']} / {r['case']}: expected {r['expect']}, got {r['got']}: {r['message']}")
    print(f"{len(b.rows) - len(bad)} of {len(b.rows)} cases as expected; server alive at the end: {alive}; "
          f"table in {args.out}/cases.md")
    return 0 if not bad and alive else 1


if __name__ == "__main__":
    sys.exit(main())
