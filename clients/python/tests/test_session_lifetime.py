"""Sessions do not outlive what made them: closed on garbage collection, on Client.close, at
interpreter exit, and by the server once a killed client's connection is gone (a forgetful or
crashed script must not hold a server slot for the idle timeout); an
address without a port gets ferrogym's; an unreachable server says what to check."""
import gc
import subprocess
import sys
import time

import pytest

import ferrogym
from ferrogym import ServerError
from ferrogym.client import with_port


def sessions(address) -> int:
    with ferrogym.Client(address) as c:
        return c.server_info().sessions


def wait_for_sessions(address, n: int, bound_s: float = 60.0) -> int:
    """Polls until the server holds `n` sessions (the bound is for a close that never comes, not
    a window a loaded machine must hit); returns the count last seen."""
    t0 = time.time()
    while (now := sessions(address)) != n and time.time() - t0 < bound_s:
        time.sleep(0.1)
    return now


@pytest.fixture()
def server():
    # The default idle timeout (600 s): nothing here is reclaimed by it.
    with ferrogym.LocalServer() as s:
        yield s


def test_a_collected_session_is_closed(server):
    c = ferrogym.Client(server.address)
    s = c.create_session("mjcf", 2)
    assert sessions(server.address) == 1
    del s
    gc.collect()
    assert wait_for_sessions(server.address, 0) == 0
    c.close()


def test_closing_the_client_closes_its_open_sessions(server):
    c = ferrogym.Client(server.address)
    kept = [c.create_session("mjcf", 1) for _ in range(3)]
    kept[0].close()
    assert sessions(server.address) == 2
    c.close()
    assert sessions(server.address) == 0
    assert all(s.closed for s in kept)
    c.close()  # idempotent


def test_a_script_that_exits_without_closing_frees_its_sessions(server):
    script = (
        "import ferrogym, sys\n"
        "c = ferrogym.Client(sys.argv[1])\n"
        "s = c.create_session('mjcf', 4)\n"
        "s.reset(seed=0)\n"
        "print('created', flush=True)\n"
    )
    out = subprocess.run([sys.executable, "-c", script, server.address], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and "created" in out.stdout, out.stderr
    assert sessions(server.address) == 0, "closed at interpreter exit, not after the 600 s idle timeout"


def test_a_killed_scripts_session_is_reclaimed_once_its_connection_closes():
    # SIGKILL: no finalizer runs, nothing closes the session; the server sees the connection go.
    with ferrogym.LocalServer("--max-sessions", "1", "--orphan-grace-s", "1") as server:
        script = (
            "import ferrogym, os, sys\n"
            "c = ferrogym.Client(sys.argv[1])\n"
            "s = c.create_session('mjcf', 4)\n"
            "s.reset(seed=0)\n"
            "print('created', flush=True)\n"
            "os.kill(os.getpid(), 9)\n"
        )
        out = subprocess.run([sys.executable, "-c", script, server.address], capture_output=True, text=True,
                             timeout=120)
        assert out.returncode == -9 and "created" in out.stdout, out.stderr
        # The slot comes back after the 1 s grace, not the 600 s idle timeout.
        assert wait_for_sessions(server.address, 0) == 0
        with ferrogym.Client(server.address) as c:
            c.create_session("mjcf", 1).close()


def test_an_address_without_a_port_gets_ferrogyms():
    assert with_port("localhost") == "localhost:50051"
    assert with_port("127.0.0.1:7000") == "127.0.0.1:7000"
    assert with_port("[::1]") == with_port("::1") == "[::1]:50051"
    assert with_port("[::1]:9") == "[::1]:9" and with_port("unix:/tmp/s") == "unix:/tmp/s"
    assert ferrogym.Client("localhost").address == "localhost:50051"


def test_an_unreachable_server_asks_whether_ferrogym_serve_runs():
    # A port nothing listens on (the server fixture is not started here).
    c = ferrogym.Client("127.0.0.1:9", timeout=10)
    with pytest.raises(ServerError) as e:
        c.server_info()
    assert e.value.code.name == "UNAVAILABLE"
    assert "ferrogym serve" in str(e.value) and "127.0.0.1:9" in str(e.value), str(e.value)
    c.close()
