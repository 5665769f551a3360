"""The live viewer (`serve --viewer`) in a real headless Chromium: the page lists a stepping
session and shows its frames; the MJPEG stream keeps to its frame-rate cap; the token rule."""
import io
import json
import subprocess
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from PIL import Image

import ferrogym

CHROMIUM = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=8000"]


@pytest.fixture()
def viewer_server():
    with ferrogym.LocalServer("--viewer", "127.0.0.1:0", "--viewer-fps", "5") as srv:
        with ferrogym.Client(srv.address) as c:
            s = c.create_session("panda-reach", 2)
            s.reset(seed=4)
            stop = threading.Event()

            def step():
                rng = np.random.default_rng(0)
                while not stop.is_set():
                    s.step(rng.uniform(-1, 1, (2, 7)).astype(np.float32))
                    time.sleep(0.01)

            t = threading.Thread(target=step)
            t.start()

            def pause():
                """Stop the random stepping and put env 0 back at its seed-4 start, where the goal is
                in view: random arm poses can hide the small goal sphere behind a link."""
                stop.set()
                t.join()
                s.reset(seed=4)

            try:
                yield srv, s, pause
            finally:
                stop.set()
                t.join()


def test_the_page_in_headless_chromium_lists_the_session_and_shows_its_frames(viewer_server, tmp_path):
    srv, s, pause = viewer_server
    dom = subprocess.run(CHROMIUM + ["--dump-dom", srv.viewer_url], capture_output=True, text=True, timeout=120).stdout
    assert s.id[:8] in dom and "panda-reach" in dom, dom[-2000:]
    assert f"/frame/{s.id}" in dom  # the image asks for the chosen session's frames
    pause()
    shot = tmp_path / "viewer.png"
    subprocess.run(CHROMIUM + ["--window-size=1000,700", f"--screenshot={shot}", srv.viewer_url],
                   capture_output=True, timeout=120, check=True)
    img = np.asarray(Image.open(shot).convert("RGB")).astype(float)
    frame = img[175:640, 30:660]  # where the page puts the 640×480 frame
    # Not blank: the arm (grey) and the goal (green) on the black background.
    assert frame.std() > 10 and (frame[..., 1] - frame[..., 0] > 60).sum() > 50


def test_stream_keeps_to_its_rate_cap_and_frames_are_jpeg(viewer_server):
    srv, s, _ = viewer_server
    one = urllib.request.urlopen(f"{srv.viewer_url}frame/{s.id}?env=1&camera=side&width=160&height=120").read()
    assert Image.open(io.BytesIO(one)).size == (160, 120)
    r = urllib.request.urlopen(f"{srv.viewer_url}stream/{s.id}?width=64&height=48", timeout=10)
    assert r.headers["Content-Type"].startswith("multipart/x-mixed-replace")
    # Eight frames, however long a loaded machine takes to render them (the bound is for a stream
    # that never delivers); at a cap of 5 fps they cannot come faster than 7 intervals of 0.2 s.
    buf, t0 = b"", time.time()
    while buf.count(b"--frame") < 8 and time.time() - t0 < 120:
        buf += r.read1(65536)
    elapsed = time.time() - t0
    r.close()
    n = buf.count(b"--frame")
    assert n >= 8, f"{n} frames in {elapsed:.1f} s"
    assert (n - 1) / elapsed <= 5 * 1.2, f"{n} frames in {elapsed:.2f} s at a cap of 5 fps"
    for bad in [f"frame/{s.id}?env=2", f"frame/{s.id}?camera=nope", f"frame/{s.id}?width=99999", "frame/nosuch",
                f"stream/{s.id}?camera=nope", f"stream/{s.id}?env=2"]:
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(srv.viewer_url + bad)
        assert e.value.code in (400, 404), bad
    sessions = json.loads(urllib.request.urlopen(srv.viewer_url + "api/sessions").read())
    assert sessions["max_fps"] == 5 and sessions["sessions"][0]["steps"] > 0


def test_viewer_token_rule():
    with ferrogym.LocalServer("--viewer", "127.0.0.1:0", token="s3cret") as srv:
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(srv.viewer_url + "api/sessions")
        assert e.value.code == 401
        assert json.loads(urllib.request.urlopen(srv.viewer_url + "api/sessions?token=s3cret").read())["sessions"] == []
    r = subprocess.run([ferrogym.launch.find_binary(), "serve", "--addr", "127.0.0.1:0", "--viewer", "0.0.0.0:0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "refusing" in r.stderr
