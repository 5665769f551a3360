"""A client that dies mid-session does not hurt another; its session is reclaimed."""
import subprocess
import sys
import time

import numpy as np

import ferrogym

DYING = r"""
import os, sys, numpy as np, ferrogym
s = ferrogym.Client(sys.argv[1]).create_session("panda-reach", 4)
s.reset(seed=0)
for _ in range(5):
    s.step(np.zeros((4, 7)))
print("stepping", flush=True)
os.kill(os.getpid(), 9)  # die without closing anything
"""


def test_dying_client_does_not_hurt_another():
    with ferrogym.LocalServer("--idle-timeout-s", "1") as srv:
        # The other client starts first: its Python start-up can take longer than the 1 s idle
        # timeout on a loaded machine, and sessions of ours opened before it would be reaped.
        proc = subprocess.Popen([sys.executable, "-c", DYING, srv.address], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "stepping"
        c = ferrogym.Client(srv.address)
        mine = c.create_session("mjcf", 2)
        mine.reset(seed=1)
        ref = ferrogym.Client(srv.address).create_session("mjcf", 2)
        ref.reset(seed=1)
        deadline = time.time() + 2.5
        steps = 0
        while time.time() < deadline or proc.poll() is None:
            a = np.full((2, 1), 0.25, dtype=np.float32)
            r = mine.step(a)
            rr = ref.step(a)
            np.testing.assert_array_equal(r.obs, rr.obs)  # unaffected by the other client
            steps += 1
            time.sleep(0.05)
        assert proc.returncode == -9 and steps > 10
        # the dead client's session was reclaimed by the idle timeout; ours (in use) was not
        info = c.server_info()
        assert info.sessions == 2 and info.total_envs == 4
        mine.step(np.zeros((2, 1)))
