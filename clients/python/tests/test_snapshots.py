"""Env state snapshots from Python: a restored env continues the saved run bit for bit (in another
session, on another server process), branches agree, vector envs restore a subset of env ids, and
bad snapshots are refused with INVALID_ARGUMENT and change nothing."""
import grpc
import numpy as np
import pytest

import ferrogym
from ferrogym import ServerError


def env_ids(address):
    with ferrogym.Client(address) as c:
        return [e.id for e in c.list_envs() if e.spec is not None]


def actions_for(env, n, seed):
    """n reproducible actions inside the env's action bounds (uniform in [-1, 1] where unbounded)."""
    space = env.action_space
    low = np.where(np.isfinite(space.low), space.low, -1.0)
    high = np.where(np.isfinite(space.high), space.high, 1.0)
    rng = np.random.default_rng(seed)
    return [rng.uniform(low, high).astype(np.float32) for _ in range(n)]


def run(env, actions):
    """Steps `env` through `actions`, resetting (unseeded, so continuing its random stream) after
    an episode ends; returns every step's and reset's results."""
    rows = []
    for a in actions:
        obs, rew, term, trunc, info = env.step(a)
        rows.append((obs, rew, term, trunc, info))
        if term or trunc:
            obs, info = env.reset()
            rows.append((obs, 0.0, False, False, info))
    return rows


def assert_same_rows(got, want):
    assert len(got) == len(want)
    for t, ((o, r, te, tr, i), (wo, wr, wte, wtr, wi)) in enumerate(zip(got, want)):
        assert np.array_equal(o, wo), f"observation differs at step {t}"
        assert np.array_equal(np.float32(r), np.float32(wr)), f"reward differs at step {t}: {r} vs {wr}"
        assert (te, tr) == (wte, wtr), f"episode end differs at step {t}"
        assert i == wi, f"info differs at step {t}"


def test_remote_env_restore_continues_bit_for_bit(address):
    for env_id in env_ids(address):
        a = ferrogym.RemoteEnv(env_id, address=address)
        b = ferrogym.RemoteEnv(env_id, address=address)  # a fresh env in another session
        try:
            a.reset(seed=5)
            acts = actions_for(a, 15, seed=1)
            last = run(a, acts[:5])[-1]
            snap = a.get_state()
            assert isinstance(snap, bytes) and snap
            want = run(a, acts[5:])
            obs, info = b.set_state(snap)
            assert np.array_equal(obs, last[0]) and info == last[4], env_id  # as saved
            assert_same_rows(run(b, acts[5:]), want)
        finally:
            a.close()
            b.close()


def test_restore_crosses_episode_ends_and_server_restarts(address):
    # Short episodes: the continuation ends two episodes, and the unseeded resets after them must
    # continue the saved random stream; the restore runs on a second server process.
    a = ferrogym.RemoteEnv("mjcf", address=address, max_episode_steps=4)
    a.reset(seed=9)
    acts = actions_for(a, 11, seed=2)
    run(a, acts[:3])
    snap = a.get_state()
    want = run(a, acts[3:])
    assert sum(r[3] for r in want) == 2  # two time limits in the continuation
    a.close()
    with ferrogym.LocalServer() as other:
        b = ferrogym.RemoteEnv("mjcf", address=other.address, max_episode_steps=4)
        b.set_state(snap)
        assert_same_rows(run(b, acts[3:]), want)
        b.close()


def test_restore_at_an_episode_end_needs_a_reset_as_the_saved_env(address):
    a = ferrogym.RemoteEnv("mjcf", address=address, max_episode_steps=3)
    a.reset(seed=4)
    acts = actions_for(a, 3, seed=3)
    for act in acts:
        obs, _, term, trunc, info = a.step(act)
    assert trunc and info["end_reason"] == "time_limit"
    snap = a.get_state()
    b = ferrogym.RemoteEnv("mjcf", address=address, max_episode_steps=3)
    obs_b, info_b = b.set_state(snap)
    assert np.array_equal(obs_b, obs) and info_b == info
    with pytest.raises(ServerError):
        b.step(acts[0])  # the saved episode has ended
    want, _ = a.reset()
    got, _ = b.reset()
    assert np.array_equal(got, want)
    a.close()
    b.close()


def test_branches_from_one_snapshot(address):
    env = ferrogym.RemoteEnv("panda-reach", address=address)
    env.reset(seed=3)
    run(env, actions_for(env, 4, seed=0))
    snap = env.get_state()
    first = run(env, actions_for(env, 6, seed=10))
    env.set_state(snap)
    other = run(env, actions_for(env, 6, seed=11))
    assert not np.array_equal(other[-1][0], first[-1][0])  # different actions, different branch
    env.set_state(snap)
    assert_same_rows(run(env, actions_for(env, 6, seed=10)), first)
    env.close()


def test_session_snapshots_and_restored_rows(client):
    with client.create_session("mjcf", 3, config={"max_episode_steps": 50}) as s:
        s.reset(seed=1)
        for _ in range(4):
            last = s.step(np.full((3, 1), 0.2, dtype=np.float32))
        snaps = s.get_state()
        assert len(snaps) == 3 and all(isinstance(x, bytes) for x in snaps)
        assert len(s.get_state(env_ids=[2, 0])) == 2
        s.step(np.zeros((3, 1), dtype=np.float32))
        r = s.set_state([snaps[2], snaps[0]], env_ids=[2, 0])
        assert list(r.env_ids) == [2, 0]
        assert np.array_equal(r.obs, last.obs[[2, 0]]) and np.array_equal(r.info, last.info[[2, 0]])
        assert np.array_equal(r.episode_length, last.episode_length[[2, 0]])
        assert np.array_equal(r.episode_return, last.episode_return[[2, 0]])


def test_vector_env_restores_a_subset_of_env_ids(address):
    def make(n):
        return ferrogym.RemoteVectorEnv("mjcf", num_envs=n, address=address, autoreset_mode="next-step",
                                        max_episode_steps=4)

    rng = np.random.default_rng(7)
    acts = [rng.uniform(-1, 1, (4, 1)).astype(np.float32) for _ in range(6)]
    with make(4) as a, make(3) as b:
        a.reset(seed=1)
        for act in acts[:2]:
            saved_obs = a.step(act)[0]
        snaps = a.get_state(env_ids=[1, 3])
        assert len(snaps) == 2
        # The continuation ends the episodes (step 4) and autoresets them (step 5).
        want = [a.step(act) for act in acts[2:]]
        assert want[1][3].all() and (want[2][1] == 0).all()

        b.reset(seed=100)
        untouched = b.step(np.zeros((3, 1), np.float32))[0][1].copy()
        obs, infos = b.set_state(snaps, env_ids=[0, 2])
        assert np.array_equal(obs[[0, 2]], saved_obs[[1, 3]])
        assert np.array_equal(obs[1], untouched)
        assert list(infos["_reward_forward"]) == [True, False, True]
        for act, (wobs, wrew, wterm, wtrunc, winfos) in zip(acts[2:], want):
            act_b = np.stack([act[1], np.zeros(1, np.float32), act[3]])
            obs, rew, term, trunc, infos = b.step(act_b)
            assert np.array_equal(obs[[0, 2]], wobs[[1, 3]])
            assert np.array_equal(rew[[0, 2]], wrew[[1, 3]])
            assert np.array_equal(term[[0, 2]], wterm[[1, 3]])
            assert np.array_equal(trunc[[0, 2]], wtrunc[[1, 3]])
            assert np.array_equal(infos["reward_forward"][[0, 2]], winfos["reward_forward"][[1, 3]])


def test_sb3_vec_env_restore(address):
    pytest.importorskip("stable_baselines3")
    from ferrogym.sb3 import FerroGymVecEnv

    env = FerroGymVecEnv("mjcf", num_envs=2, address=address, max_episode_steps=3)
    env.seed(2)
    env.reset()
    act = np.full((2, 1), 0.4, dtype=np.float32)
    saved = env.step(act)[0]
    snaps = env.get_state()
    want = [env.step(act) for _ in range(3)]  # ends and autoresets both envs
    assert np.array_equal(env.set_state(snaps), saved)
    for wobs, wrew, wdones, winfos in want:
        obs, rew, dones, infos = env.step(act)
        assert np.array_equal(obs, wobs) and np.array_equal(rew, wrew) and np.array_equal(dones, wdones)
        for i, w in zip(infos, winfos):
            if "terminal_observation" in w:
                assert np.array_equal(i["terminal_observation"], w["terminal_observation"])
    env.close()


def refused(call):
    with pytest.raises(ServerError) as e:
        call()
    assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT and e.value.details
    return e.value.details


def test_bad_snapshots_are_refused_and_change_nothing(address):
    env = ferrogym.RemoteEnv("mjcf", address=address)
    ref = ferrogym.RemoteEnv("mjcf", address=address)
    other_config = ferrogym.RemoteEnv("mjcf", address=address, frame_skip=4)
    try:
        env.reset(seed=6)
        other_config.reset(seed=6)
        acts = actions_for(env, 10, seed=4)
        run(env, acts[:3])
        snap = env.get_state()
        refused(lambda: env.set_state(snap[: len(snap) // 2]))
        refused(lambda: env.set_state(snap[:-1]))
        refused(lambda: env.set_state(snap + b"\0"))
        refused(lambda: env.set_state(bytes([snap[0] ^ 0xFF]) + snap[1:]))
        refused(lambda: env.set_state(b""))
        assert "frame_skip" in refused(lambda: env.set_state(other_config.get_state()))
        refused(lambda: env.session.set_state([snap, snap]))
        refused(lambda: env.session.set_state([]))
        # The env was left as it was: it continues exactly as a restore of its state does.
        ref.set_state(snap)
        assert_same_rows(run(env, acts[3:]), run(ref, acts[3:]))
    finally:
        env.close()
        ref.close()
        other_config.close()


def test_vector_env_wrong_counts_are_refused(address):
    with ferrogym.RemoteVectorEnv("mjcf", num_envs=2, address=address) as v:
        v.reset(seed=0)
        snaps = v.get_state()
        refused(lambda: v.set_state(snaps[:1]))
        refused(lambda: v.set_state(snaps + snaps))
        refused(lambda: v.set_state(snaps, env_ids=[1]))
        with pytest.raises(TypeError):
            v.session.set_state(snaps[0])  # one byte string, not a sequence of them
        v.step(np.zeros((2, 1), np.float32))


def test_panda_reach_snapshot_does_not_restore_into_capsule_track(address):
    panda = ferrogym.RemoteEnv("panda-reach", address=address)
    capsule = ferrogym.RemoteEnv("capsule-track", address=address)
    try:
        panda.reset(seed=0)
        capsule.reset(seed=0)
        snap = panda.get_state()
        details = refused(lambda: capsule.set_state(snap))
        assert "panda-reach" in details
        capsule.step(capsule.action_space.sample())  # still stepping
    finally:
        panda.close()
        capsule.close()
