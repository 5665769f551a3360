"""The remote client's two transports (issue 35 part 2): the Rust gRPC client inside the extension
("native") and grpcio. The same calls give the same replies, errors and codes on both; "auto"
picks native where it can and grpcio where it cannot; Ctrl-C stops a call that waits, on the
local engine and on the native transport alike."""
import os
import signal
import socket
import threading

import grpc
import numpy as np
import pytest

import ferrogym
from ferrogym import client as client_module

pytestmark = pytest.mark.skipif(not client_module.native_transport_available(), reason="the extension is not built")

TRANSPORTS = ["native", "grpcio"]


def actions_for(t, n, a):
    return np.cos(0.29 * (t + np.arange(n * a, dtype=np.float32))).reshape(n, a).astype(np.float32)


def test_auto_picks_native_for_host_port_and_grpcio_where_native_cannot_go(address, monkeypatch):
    monkeypatch.delenv("FERROGYM_TRANSPORT", raising=False)
    with ferrogym.Client(address) as c:
        assert c.transport == "native" and c.server_info().protocol_version == 1
    with ferrogym.Client(address, root_certificates=b"-----BEGIN CERTIFICATE-----\n") as c:
        assert c.transport == "grpcio", "TLS stays on grpcio unless asked"
    with ferrogym.Client("unix:/nonexistent.sock") as c:
        assert c.transport == "grpcio", "a gRPC target URI is grpcio's"
    monkeypatch.setenv("FERROGYM_TRANSPORT", "grpcio")
    with ferrogym.Client(address) as c:
        assert c.transport == "grpcio"
    monkeypatch.setenv("FERROGYM_TRANSPORT", "carrier-pigeon")
    with pytest.raises(ValueError, match="FERROGYM_TRANSPORT"):
        ferrogym.Client(address)
    # Without the extension: grpcio, and asking for native says why it cannot be had.
    monkeypatch.delenv("FERROGYM_TRANSPORT")
    monkeypatch.setattr(client_module, "_native_transport", lambda: None)
    with ferrogym.Client(address) as c:
        assert c.transport == "grpcio" and c.server_info().protocol_version == 1
    with pytest.raises(ValueError, match="needs the ferrogym._native extension"):
        ferrogym.Client(address, transport="native")


@pytest.mark.parametrize("env_id,config", [("mjcf", {}), ("panda-reach", {"task": "task1"})])
def test_both_transports_give_bit_identical_trajectories(address, env_id, config):
    n = 3
    envs = [ferrogym.RemoteVectorEnv(env_id, num_envs=n, address=address, transport=t, autoreset_mode="same-step",
                                     max_episode_steps=15, **config) for t in TRANSPORTS]
    try:
        assert [e.client.transport for e in envs] == TRANSPORTS
        first = [e.reset(seed=[3, 4, 5]) for e in envs]
        np.testing.assert_array_equal(first[0][0], first[1][0])
        a = envs[0].single_action_space.shape[0]
        for t in range(20):  # past an episode's end: finals and autoreset too
            act = actions_for(t, n, a)
            (o0, r0, te0, tr0, i0), (o1, r1, te1, tr1, i1) = (e.step(act) for e in envs)
            np.testing.assert_array_equal(o0, o1)
            np.testing.assert_array_equal(r0, r1)
            np.testing.assert_array_equal(te0, te1)
            np.testing.assert_array_equal(tr0, tr1)
            assert sorted(i0) == sorted(i1)
        snaps = [e.get_state() for e in envs]
        assert snaps[0] == snaps[1], "the same state, byte for byte"
        frames = [e.session.render(width=32, height=24) for e in envs]
        np.testing.assert_array_equal(frames[0], frames[1])
    finally:
        for e in envs:
            e.close()


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_errors_carry_the_same_codes_and_messages(address, transport):
    with ferrogym.Client(address, transport=transport) as c:
        with pytest.raises(ferrogym.ServerError) as e:
            c.create_session("no-such-env")
        assert e.value.code == grpc.StatusCode.NOT_FOUND and "no-such-env" in e.value.details
        with c.create_session("mjcf", num_envs=2) as s:
            s.reset(seed=0)
            with pytest.raises(ferrogym.ServerError) as e:
                s.step(np.full((2, 1), np.nan, np.float32))
            assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT and "finite" in e.value.details
            with pytest.raises(ferrogym.ServerError) as e:
                s.step(np.zeros((3, 1), np.float32))
            assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT
            assert s.step(np.zeros((2, 1), np.float32)).obs.shape == (2, 4), "the session lives on"
        with pytest.raises(ferrogym.ServerError) as e:
            s.step(np.zeros((2, 1), np.float32))
        assert e.value.code == grpc.StatusCode.NOT_FOUND
    # Nobody listening: UNAVAILABLE, and the message says what to do.
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with ferrogym.Client(f"127.0.0.1:{port}", transport=transport, timeout=5.0) as c:
        with pytest.raises(ferrogym.ServerError) as e:
            c.server_info()
        assert e.value.code == grpc.StatusCode.UNAVAILABLE and "ferrogym serve" in e.value.details


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_tokens_and_deadlines_on_both_transports(transport):
    with ferrogym.LocalServer(token="s3cret") as srv:
        with ferrogym.Client(srv.address, transport=transport) as c:
            with pytest.raises(ferrogym.ServerError) as e:
                c.server_info()
            assert e.value.code == grpc.StatusCode.UNAUTHENTICATED
        with ferrogym.Client(srv.address, token="s3cret", transport=transport) as c:
            assert c.server_info().protocol_version == 1
    # A server that accepts the connection and never answers: the deadline ends the call.
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)
        with ferrogym.Client("127.0.0.1:%d" % silent.getsockname()[1], transport=transport, timeout=0.3) as c:
            with pytest.raises(ferrogym.ServerError) as e:
                c.server_info()
            assert e.value.code == grpc.StatusCode.DEADLINE_EXCEEDED


@pytest.fixture()
def python_handles_ctrl_c():
    """Python's own SIGINT handler (KeyboardInterrupt) for the test, whatever an earlier test in
    this process left installed, restored after. In one full-suite run a SIGINT raised nothing
    here (which earlier test left that is not known: Ray's driver connection alone does not)."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


def interrupt_soon(delay_s=0.3):
    """SIGINT to this process after `delay_s`, as Ctrl-C would send it."""
    timer = threading.Timer(delay_s, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def test_ctrl_c_stops_a_native_call_that_waits(python_handles_ctrl_c):
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)
        # A deadline far past the signal, so that a Ctrl-C that went unseen fails the test
        # (DEADLINE_EXCEEDED) instead of hanging it.
        with ferrogym.Client("127.0.0.1:%d" % silent.getsockname()[1], transport="native", timeout=60.0) as c:
            timer = interrupt_soon()
            with pytest.raises(KeyboardInterrupt):
                c.server_info()
            timer.join()


def test_ctrl_c_stops_a_long_local_step_and_the_envs_that_ran_must_be_reset(python_handles_ctrl_c):
    # 256 cart-poles of 10^4 physics steps each on one thread: seconds of stepping, of which
    # Ctrl-C after 0.3 s lets only the envs already done (and the one running) count.
    n = 256
    v = ferrogym.make_vec("mjcf", num_envs=n, num_threads=1, frame_skip=10_000, seed=0)
    try:
        v.reset()
        zeros = np.zeros((n, 1), np.float32)
        timer = interrupt_soon()
        with pytest.raises(KeyboardInterrupt):
            v.step(zeros)
        timer.join()
        with pytest.raises(RuntimeError, match="must be reset") as e:
            v.step(zeros)
        ran = str(e.value).split("envs [", 1)[1].split("]", 1)[0].split(", ")
        assert 1 <= len(ran) < n, "the step stopped part way"
        obs = v.reset(seed=1)[0].copy()  # the arrays are the env's own: the step overwrites them
        obs2, *_ = v.step(zeros + 0.1)
        assert np.all(np.isfinite(obs2)) and not np.array_equal(obs, obs2), "stepping again after a reset"
    finally:
        v.close()
