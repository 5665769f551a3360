"""Rendering over gRPC: RemoteEnv/RemoteVectorEnv render(), Gymnasium's RecordVideo, the CLI's
videos, read back by ffmpeg (imageio-ffmpeg) as a player would."""
import subprocess

import gymnasium as gym
import imageio_ffmpeg
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ferrogym
from ferrogym.launch import find_binary


def read_video(path):
    frames = imageio_ffmpeg.read_frames(str(path))
    meta = next(frames)
    w, h = meta["size"]
    return meta, [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in frames]


def test_remote_env_renders_frames_that_follow_the_state(address):
    env = ferrogym.RemoteEnv("panda-reach", address=address, render_mode="rgb_array")
    try:
        check_env(env)
        env.reset(seed=1)
        a = env.render()
        assert a.shape == (240, 320, 3) and a.dtype == np.uint8 and a.std() > 5
        np.testing.assert_array_equal(a, env.render())  # same state, same frame
        for _ in range(10):
            env.step(np.full(7, 0.8, dtype=np.float32))
        assert np.abs(env.render().astype(int) - a).mean() > 0.5  # the arm moved
    finally:
        env.close()
    assert ferrogym.RemoteEnv("panda-reach", address=address).render() is None  # no render_mode


def test_vector_env_renders_every_env_in_one_call_and_bad_requests_are_refused(address):
    venv = ferrogym.RemoteVectorEnv("servicer-sync", 3, address=address, render_mode="rgb_array",
                                    render_width=64, render_height=48)
    try:
        venv.reset(seed=[5, 6, 7])
        frames = venv.render()
        assert frames.shape == (3, 48, 64, 3)
        s = venv.session
        assert s.cameras[0] == "chase" and "servicer" in s.cameras
        np.testing.assert_array_equal(s.render([2], width=64, height=48)[0], frames[2])
        rgb, depth = s.render([0], camera="servicer", width=32, height=16, depth=True)
        assert rgb.shape == (1, 16, 32, 3) and depth.shape == (1, 16, 32) and depth.dtype == np.float32
        assert np.isfinite(depth).all() and depth.min() > 0
        with pytest.raises(ferrogym.ServerError) as e:
            s.render(camera="nope")
        assert e.value.code.name == "INVALID_ARGUMENT" and "chase" in e.value.details
        with pytest.raises(ferrogym.ServerError) as e:
            s.render(width=5000)
        assert e.value.code.name == "INVALID_ARGUMENT"
        with pytest.raises(ferrogym.ServerError) as e:
            s.render(width=4096, height=4096, depth=True)  # 3 × 117 MB > the 64 MiB message cap
        assert e.value.code.name == "RESOURCE_EXHAUSTED"
        with pytest.raises(ferrogym.ServerError) as e:
            s.render([3])
        assert e.value.code.name == "INVALID_ARGUMENT"
        venv.step(venv.action_space.sample())  # the session still works
    finally:
        venv.close()


def test_gymnasium_record_video_writes_an_episode_ffmpeg_reads(address, tmp_path):
    env = gym.make("ferrogym/PandaReach-v0", address=address, render_mode="rgb_array", max_episode_steps=15)
    env = gym.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda ep: ep == 0, name_prefix="panda")
    env.reset(seed=2)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.full(7, 0.8, dtype=np.float32))
        done = terminated or truncated
    env.close()
    videos = sorted(tmp_path.glob("panda*.mp4"))
    assert len(videos) == 1
    meta, frames = read_video(videos[0])
    assert len(frames) == 16 and frames[0].shape == (240, 320, 3)
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 0.5


def test_cli_rollout_video_is_an_mp4_ffmpeg_decodes_at_real_time(address, tmp_path):
    out = tmp_path / "capsule.mp4"
    subprocess.run([find_binary(), "rollout", "capsule-track", "--num-envs", "1", "--steps", "40", "--video", str(out),
                    "--width", "160", "--height", "120", "--overlay"], check=True, capture_output=True)
    meta, frames = read_video(out)
    assert meta["codec"] == "h264" and meta["size"] == (160, 120)
    assert len(frames) == 41  # the reset frame and one per step
    # One frame per control period: the file plays back in real time.
    with ferrogym.Client(address) as c:
        period = next(e for e in c.list_envs() if e.id == "capsule-track").spec.control_period_s
    assert abs(meta["fps"] - 1.0 / period) < 0.01
    assert max(np.abs(f.astype(int) - frames[0]).mean() for f in frames) > 0.1
