"""Client: info, specs, tensors, sessions, and server errors as Python exceptions."""
import os
import signal
import subprocess
import sys
import time

import grpc
import numpy as np
import pytest

import ferrogym
from ferrogym import ServerError


def test_server_info_and_env_list(client):
    info = client.server_info()
    assert info.protocol_version == 1 and info.mujoco_version == "2.2.2"
    # The library the server loaded: the one FERROGYM_MUJOCO asks for (scripts/test.sh runs these
    # tests on both), else the default, the official build.
    asked = os.environ.get("FERROGYM_MUJOCO", "official")
    assert info.mujoco_library == (asked if asked in ("official", "debian") else "custom")
    assert len(info.mujoco_library_sha256) == 64
    assert "async-step" in info.capabilities
    assert info.limits.max_sessions > 0
    assert 0 < info.limits.max_session_memory_bytes <= info.limits.max_memory_bytes
    assert info.limits.compile_timeout_s > 0 and info.memory_bytes >= 0
    envs = {e.id: e for e in client.list_envs()}
    assert {"mjcf", "panda-reach"} <= set(envs)
    panda = envs["panda-reach"]
    assert panda.spec.observation_space.shape == (14,)
    assert panda.spec.action_space.shape == (7,)
    assert panda.spec.reward_terms == ("reward_tanh", "reward_bonus")
    assert panda.spec.reward_max_per_step == 130.0  # eq. 13's maximum: 30 + 100
    assert envs["mjcf"].spec.reward_max_per_step is None
    fields = {f.name: f for f in panda.config}
    assert fields["gravity_compensation"].default == "torque"  # true/false still read as torque/off
    assert fields["gravity_compensation"].choices == ("off", "torque", "zero-gravity")
    assert fields["dynamics"].default == "robosuite-1.5"
    assert fields["frame_skip"].default == 50 and fields["frame_skip"].doc


def test_session_tensors_are_numpy_arrays(client):
    with client.create_session("panda-reach", 3, config={"append_goal_and_ee": True}) as s:
        r = s.reset(seed=5)
        assert r.obs.shape == (3, 20) and r.obs.dtype == np.float32
        assert list(r.env_ids) == [0, 1, 2]
        r = s.step(np.zeros((3, 7), dtype=np.float32))
        assert r.reward.shape == (3,) and r.terminated.dtype == bool
        assert r.info.shape == (3, 3)
        np.testing.assert_allclose(r.info[:, 0] + r.info[:, 1], r.reward, rtol=1e-6)
        # async: send two envs, receive one, then the other
        s.step(np.zeros((2, 7)), env_ids=[0, 2], batch_size=0)
        got = s.step(np.zeros((1, 7)), env_ids=[1], batch_size=3)
        assert sorted(got.env_ids) == [0, 1, 2]
        # send every env with batch_size 0, then receive them without sending (the session is
        # never stuck with envs it cannot receive)
        s.step(np.zeros((3, 7)), env_ids=[0, 1, 2], batch_size=0)
        with pytest.raises(ServerError) as e:
            s.recv(4)
        assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT
        got = list(s.recv(2).env_ids) + list(s.recv(1).env_ids)
        assert sorted(got) == [0, 1, 2]
        with pytest.raises(ServerError) as e:
            s.recv(1)
        assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT
        assert s.step(np.zeros((3, 7))).obs.shape == (3, 20)


@pytest.mark.parametrize(
    "call, code",
    [
        (lambda c: c.create_session("no-such-env"), grpc.StatusCode.NOT_FOUND),
        (lambda c: c.create_session("mjcf", config={"frame_skp": 1}), grpc.StatusCode.INVALID_ARGUMENT),
        (lambda c: c.create_session("mjcf", config={"model": "../../etc/passwd"}), grpc.StatusCode.INVALID_ARGUMENT),
        (lambda c: c.create_session("mjcf", num_envs=100000), grpc.StatusCode.RESOURCE_EXHAUSTED),
    ],
)
def test_create_errors_keep_code_and_message(client, call, code):
    with pytest.raises(ServerError) as e:
        call(client)
    assert e.value.code == code and e.value.details
    assert client.server_info().protocol_version == 1  # still serving


def test_step_errors_keep_code_and_message(client):
    with client.create_session("mjcf", 2) as s:
        with pytest.raises(ServerError) as e:
            s.step(np.zeros((2, 1)))
        assert e.value.code == grpc.StatusCode.FAILED_PRECONDITION
        s.reset(seed=0)
        with pytest.raises(ServerError) as e:
            s.step(np.zeros((3, 1)))
        assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT and "[2, 1]" in e.value.details
        with pytest.raises(ServerError) as e:
            s.step(np.array([[0.0], [np.nan]]))
        assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT and "NaN" in e.value.details
        s.step(np.zeros((2, 1)))  # and the session still works
    with pytest.raises(ServerError) as e:
        s.reset()
    assert e.value.code == grpc.StatusCode.NOT_FOUND  # closed by the context manager


def test_the_reused_step_request_carries_each_calls_actions(client):
    # A sync step reuses one request message and swaps in the action bytes: the results must be
    # those of the send/recv form, which builds a fresh request every call.
    actions = [np.full((2, 1), v, np.float32) for v in (1.0, -1.0, 0.5)]
    with client.create_session("mjcf", 2) as fast, client.create_session("mjcf", 2) as fresh:
        fast.reset(seed=3)
        fresh.reset(seed=3)
        for a in actions:
            r = fast.step(a)
            q = fresh.step(a, env_ids=[0, 1])  # rows in completion order
            np.testing.assert_array_equal(r.obs, q.obs[np.argsort(q.env_ids)])
        repeated = client.create_session("mjcf", 2)
        repeated.reset(seed=3)
        for _ in actions:
            last = repeated.step(actions[0])
        assert not np.array_equal(last.obs, r.obs)  # the actions mattered
        repeated.close()


def test_token_is_required_when_set(tmp_path):
    token_file = tmp_path / "token"
    token_file.write_text("f1le-t0ken\n")
    token_file.chmod(0o600)
    for srv in (ferrogym.LocalServer(token="t0ken"), ferrogym.LocalServer("--token-file", str(token_file))):
        token = "t0ken" if srv.env.get("FERROGYM_TOKEN") else "f1le-t0ken"
        with srv:
            with pytest.raises(ServerError) as e:
                ferrogym.Client(srv.address).server_info()
            assert e.value.code == grpc.StatusCode.UNAUTHENTICATED
            assert ferrogym.Client(srv.address, token=token).server_info().protocol_version == 1
            assert token not in " ".join(srv.proc.args)  # not in the process list


def _gone(pid: int) -> bool:
    """The process has exited (no longer listed, or a zombie waiting for its reaper)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


def test_a_local_server_exits_when_its_python_process_dies_without_stopping_it():
    # os._exit skips every finaliser, as a crash or SIGKILL would: only the closed stdin pipe
    # tells the server its parent is gone.
    code = ("import os, ferrogym; s = ferrogym.LocalServer().start(); "
            "print(s.proc.pid, s.address, flush=True); os._exit(3)")
    out = subprocess.run([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                         timeout=60)
    assert out.returncode == 3
    pid = int(out.stdout.split()[0])
    deadline = time.monotonic() + 15
    while not _gone(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    if not _gone(pid):
        os.kill(pid, signal.SIGKILL)
        pytest.fail(f"the orphaned server {pid} was still running 15 s after its parent died")


def test_a_huge_env_id_gets_its_real_status(client):
    # grpc-core drops a status whose message exceeds its 8 KiB metadata limit (RESOURCE_EXHAUSTED):
    # the server cuts echoed input to a few hundred characters.
    with pytest.raises(ServerError) as e:
        client.create_session("x" * 15000)
    assert e.value.code == grpc.StatusCode.NOT_FOUND
    assert "(15000 characters)" in e.value.details and len(e.value.details) < 1000


def test_tls_with_a_self_signed_certificate(tls_files):
    cert, key = tls_files
    with ferrogym.LocalServer("--tls-cert", str(cert), "--tls-key", str(key)) as srv:
        port = srv.address.rsplit(":", 1)[1]
        c = ferrogym.Client(f"localhost:{port}", root_certificates=cert.read_bytes())
        info = c.server_info()
        assert "tls" in info.capabilities
        with c.create_session("mjcf", 1) as s:
            s.reset(seed=0)
        # A plaintext client cannot talk to it.
        with pytest.raises(ServerError):
            ferrogym.Client(f"localhost:{port}", timeout=5).server_info()
