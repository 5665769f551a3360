"""The client's records (frozen dataclasses over the replies), seeded resets with a list of seeds
(one call), and replies without finals (empty final tensors)."""
import dataclasses

import grpc
import numpy as np
import pytest

import ferrogym
from ferrogym import ServerError, StepResult
from ferrogym._proto import ferrogym_pb2 as pb


def counting_rpcs(client):
    """Counts the client's calls by RPC name."""
    calls = {}
    rpc = client._rpc

    def counted(name, request):
        calls[name] = calls.get(name, 0) + 1
        return rpc(name, request)

    client._rpc = counted
    return calls


def test_records_are_typed_frozen_dataclasses(client):
    info = client.server_info()
    envs = {e.id: e for e in client.list_envs()}
    field = envs["panda-reach"].config[0]
    spec = envs["panda-reach"].spec
    for record in (info, info.limits, envs["panda-reach"], field, spec, spec.observation_fields[0]):
        assert dataclasses.is_dataclass(record) and type(record).__dataclass_params__.frozen, type(record)
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.sessions = 3
    assert isinstance(info.limits.idle_timeout_s, float) and isinstance(field.choices, tuple)
    assert spec.physics_steps_per_step == 50 and spec.observation_fields[0].name
    with client.create_session("mjcf", 2) as s:
        r = s.reset(seed=1)
        assert type(r) is StepResult and dataclasses.is_dataclass(r)
        assert not hasattr(r, "__getattr__") and not hasattr(StepResult, "__getattr__")
        names = [f.name for f in dataclasses.fields(StepResult)]
        assert names == ["env_ids", "obs", "reward", "terminated", "truncated", "info", "is_first", "has_final",
                         "final_obs", "final_info", "end_reasons", "episode_return", "episode_length",
                         "pixels", "final_pixels"]
        assert r.pixels is None and r.final_pixels is None, "a state-only env sends no images"
        with pytest.raises(dataclasses.FrozenInstanceError):
            r.obs = np.zeros((2, 4))
        # Decoded once, without copies: read-only views over the reply's bytes, bools as bools.
        assert r.obs.dtype == np.float32 and r.obs.shape == (2, 4) and not r.obs.flags.writeable
        assert r.is_first.dtype == bool and r.is_first.all() and not r.has_final.any()
        assert r.env_ids.tolist() == [0, 1] and r.end_reasons == ("", "")
        assert r.episode_length.dtype == np.uint32 and r.episode_return.dtype == np.float64


def test_a_list_of_seeds_is_one_reset_call_with_each_env_seeded_exactly(address):
    seeds = [12, 3, 2**64 - 1, 7]
    singles = []
    with ferrogym.Client(address) as c:
        for s in seeds:
            with c.create_session("mjcf", 1) as one:
                singles.append(one.reset(seed=s).obs[0].copy())  # env 0 gets exactly its seed
    v = ferrogym.RemoteVectorEnv("mjcf", num_envs=4, address=address)
    try:
        calls = counting_rpcs(v.client)
        obs, infos = v.reset(seed=seeds)
        assert calls == {"Reset": 1}
        np.testing.assert_array_equal(obs, np.stack(singles))
        assert not np.array_equal(singles[0], singles[1])  # the seeds matter
        # With a mask: still one call; the masked envs get their own seeds, the others are kept.
        v.step(np.full((4, 1), 0.3))
        before, _ = v.reset()  # unseeded: continues each env's stream
        mask = np.array([False, True, False, True])
        obs, infos = v.reset(seed=seeds[::-1], options={"reset_mask": mask})
        assert calls == {"Reset": 3, "Step": 1}
        np.testing.assert_array_equal(obs[1], singles[2])
        np.testing.assert_array_equal(obs[3], singles[0])
        np.testing.assert_array_equal(obs[~mask], before[~mask])
        assert list(infos["_reward_forward"]) == mask.tolist()
        with pytest.raises(ValueError):
            v.reset(seed=[1, 2])  # Gymnasium's rule: one seed per sub-env
    finally:
        v.close()


def test_a_wrong_seed_count_is_refused_and_the_session_keeps_serving(client):
    with client.create_session("mjcf", 3) as s:
        with pytest.raises(ServerError) as e:
            s.reset(seed=[1, 2])
        assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT
        assert "2 seeds for a reset of 3 envs" in e.value.details
        with pytest.raises(ServerError) as e:
            s.reset(env_ids=[0, 2], seed=[1, 2, 3])
        assert e.value.code == grpc.StatusCode.INVALID_ARGUMENT
        r = s.reset(env_ids=[2, 0], seed=[5, 6])
        assert r.env_ids.tolist() == [2, 0]
        s.reset(seed=[7, 8, 9])
        s.step(np.zeros((3, 1)))  # the session still works


def test_finals_are_empty_unless_a_row_has_one(client):
    with client.create_session("mjcf", 2, config={"max_episode_steps": 2}, autoreset="next-step") as s:
        s.reset(seed=0)
        for _ in range(3):  # the episode ends at step 2; step 3 is the reset
            req = pb.StepRequest(session_id=s.id, actions=ferrogym.tensors.encode_f32(np.zeros((2, 1))))
            raw = client._rpc("Step", req).result
            assert list(raw.final_obs.shape) == [0, 4] and not raw.final_obs.data
            assert list(raw.final_info.shape) == [0, len(s.spec.info_names)] and not raw.final_info.data
            r = StepResult.from_proto(raw)
            assert r.final_obs is None and r.final_info is None and not r.has_final.any()
    with client.create_session("mjcf", 2, config={"max_episode_steps": 2}, autoreset="same-step") as s:
        s.reset(seed=0)
        r = s.step(np.zeros((2, 1)))
        assert r.final_obs is None  # nothing ended yet
        r = s.step(np.zeros((2, 1)))
        assert r.has_final.all() and r.truncated.all()
        assert r.final_obs.shape == (2, 4) and r.final_info.shape == (2, len(s.spec.info_names))
        assert not np.array_equal(r.final_obs, r.obs)  # obs is the new episode's first


def test_vector_env_keeps_gymnasium_final_semantics_with_empty_finals(address):
    with ferrogym.RemoteVectorEnv("mjcf", num_envs=2, address=address, autoreset_mode="same-step",
                                  max_episode_steps=2) as v:
        v.reset(seed=1)
        _, _, _, _, infos = v.step(np.zeros((2, 1)))
        assert "final_obs" not in infos and "final_info" not in infos
        _, _, _, trunc, infos = v.step(np.zeros((2, 1)))
        assert trunc.all() and infos["_final_obs"].all() and infos["_final_info"].all()
        assert infos["final_obs"][0].shape == (4,) and set(infos["final_info"][1]) >= {"reward_forward"}
    with ferrogym.RemoteVectorEnv("mjcf", num_envs=2, address=address, max_episode_steps=2) as v:
        v.reset(seed=1)
        for _ in range(3):
            *_, infos = v.step(np.zeros((2, 1)))
            assert "final_obs" not in infos
