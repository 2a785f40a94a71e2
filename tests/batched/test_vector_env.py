"""DroneNavVectorEnv as Gymnasium tests its own vector envs: spaces, dtypes, seeding, autoreset.

(Gymnasium has no vector-env checker; these mirror tests/vector/test_vector_env.py and the
CartPoleVectorEnv tests of Gymnasium 1.x.)
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import sh_gym
from sh_gym.batched.vector_env import DroneNavVectorEnv
from sh_gym.sim.lidar import LidarConfig

SMALL = {"lidar": LidarConfig(n_rays=64)}


def _make(env_id="ShGym/NarrowGap-v1", n=3, **kw):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **{**SMALL, **kw})  # fmt: skip


@pytest.mark.parametrize("env_id", sh_gym.ENV_IDS)
def test_every_id_makes_a_batched_vector_env(env_id):
    envs = _make(env_id, n=2)
    assert isinstance(envs.unwrapped, DroneNavVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    single = gym.make(env_id, **SMALL)
    assert envs.single_observation_space == single.observation_space
    assert envs.single_action_space == single.action_space
    obs, info = envs.reset(seed=5)
    assert obs in envs.observation_space
    o1, i1 = single.reset(seed=6)  # world 1 is the single env seeded 6
    for k in o1:
        np.testing.assert_array_equal(obs[k][1], o1[k])
    assert info["min_clearance"][1] == pytest.approx(i1["min_clearance"], abs=2e-3)
    obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert obs in envs.observation_space
    assert rew.shape == term.shape == trunc.shape == (2,)
    assert rew.dtype == np.float64 and term.dtype == trunc.dtype == np.bool_
    envs.close()
    single.close()


def test_spaces_and_dtypes():
    envs = _make(n=4)
    assert envs.num_envs == 4
    assert envs.observation_space["lidar"].shape == (4, 64)
    assert envs.action_space.shape == (4, 4) and envs.action_space.dtype == np.float32
    obs, _ = envs.reset(seed=0)
    assert all(v.dtype == np.float32 for v in obs.values())
    assert obs["state"].shape == (4, 13) and obs["goal"].shape == (4, 3)


def test_seeding_is_deterministic_and_seed_dependent():
    a, b, c = _make("ShGym/Forest-v1"), _make("ShGym/Forest-v1"), _make("ShGym/Forest-v1")
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=1)
    oc, _ = c.reset(seed=2)
    actions = np.random.default_rng(0).uniform(-1, 1, (10, 3, 4)).astype(np.float32)
    for act in actions:
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        np.testing.assert_array_equal(ra, rb)
    assert not np.array_equal(oa["lidar"], oc["lidar"])  # another seed, other forests
    # world i seeded s + i: world 0 of seed 2 is world 1 of seed 1
    a2, _ = a.reset(seed=1)
    np.testing.assert_array_equal(a2["lidar"][1], oc["lidar"][0])


def test_next_step_autoreset():
    envs = _make(n=2, time_limit=0.3)  # 3 decision steps
    envs.reset(seed=0)
    zero = np.zeros((2, 4), np.float32)
    for _ in range(2):
        _, _, term, trunc, _ = envs.step(zero)
        assert not (term.any() or trunc.any())
    _, _, term, trunc, _ = envs.step(zero)
    assert trunc.all() and not term.any()  # time limit: truncated, never terminated
    obs, rew, term, trunc, info = envs.step(np.ones((2, 4), np.float32))  # action ignored
    starts = [spec.start_position for spec in envs.unwrapped.specs]  # new episodes' starts
    np.testing.assert_array_equal(obs["state"][:, :3], np.float32(starts))
    assert (obs["state"][:, 3:6] == 0).all() and (info["sim_time"] == 0).all()
    assert (rew == 0).all() and not term.any() and not trunc.any()
    assert not info["_reward_progress"].any() and info["_min_clearance"].all()


def test_same_step_autoreset_reports_the_final_obs():
    envs = _make(n=2, time_limit=0.2, autoreset_mode="same_step")
    assert envs.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    envs.reset(seed=0)
    fwd = np.tile(np.float32([1, 0, 0, 0]), (2, 1))
    envs.step(fwd)
    obs, rew, term, trunc, info = envs.step(fwd)
    assert trunc.all()
    assert info["_final_obs"].all() and info["final_obs"][0]["state"][3] > 0.1  # moving
    starts = [spec.start_position for spec in envs.unwrapped.specs]
    np.testing.assert_array_equal(obs["state"][:, :3], np.float32(starts))  # already reset
    assert info["final_info"]["reward_progress"][0] > 0


def test_disabled_autoreset_needs_a_masked_reset():
    envs = _make(n=2, time_limit=0.1, autoreset_mode="disabled")
    envs.reset(seed=0)
    zero = np.zeros((2, 4), np.float32)
    _, _, _, trunc, _ = envs.step(zero)
    assert trunc.all()
    with pytest.raises(ValueError, match="reset_mask"):
        envs.step(zero)
    envs.reset(options={"reset_mask": np.array([True, True])})
    envs.step(zero)


def test_out_of_bounds_is_penalised_like_a_collision():
    envs = _make(n=2)
    envs.reset(seed=0)
    act = np.float32([[0, 0, 1, 0], [0, 0, -1, 0]])  # up out of the volume; into the floor
    ended = {}
    for _ in range(60):
        _, rew, term, _, info = envs.step(act)
        for i in np.flatnonzero(term):
            ended.setdefault(int(i), (info["out_of_bounds"][i], info["collision"][i], rew[i],
                                      info["reward_out_of_bounds"][i]))  # fmt: skip
        if len(ended) == 2:
            break
    assert ended[0][:2] == (True, False) and ended[0][3] == -10.0 and ended[0][2] < -9
    assert ended[1][1] and ended[1][3] == 0.0 and ended[1][2] < -9  # a crash: no double penalty


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        _make(autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="num_envs"):
        DroneNavVectorEnv(num_envs=0)
    envs = _make(n=2)
    with pytest.raises(gym.error.ResetNeeded):
        envs.step(np.zeros((2, 4), np.float32))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((3, 4), np.float32))
    with pytest.raises(ValueError, match="finite"):
        envs.step(np.full((2, 4), np.nan, np.float32))


def test_autoresets_beside_the_kernels_give_the_answers_of_doing_them_in_turn():
    """NEXT_STEP autoresets draw scenarios while a worker thread runs the kernels: same
    observations, rewards and infos as drawing after the kernels, and the worker runs the
    caller's numba thread count (a per-thread setting)."""
    import numba

    runs = []
    for overlap in (True, False):
        envs = _make("ShGym/Forest-v1", n=4, max_episode_steps=2)  # a reset every 3rd step
        envs.unwrapped._overlap_resets = overlap
        obs, _ = envs.reset(seed=3)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(7):
            obs, rew, term, trunc, info = envs.step(rng.uniform(-1, 1, (4, 4)))
            out.append((obs, rew, term, trunc, info["min_clearance"]))
        if overlap:
            assert envs.unwrapped._executor is not None  # the worker did run
            before = numba.get_num_threads()
            numba.set_num_threads(1)
            try:
                for _ in range(3):  # one of them autoresets
                    envs.step(rng.uniform(-1, 1, (4, 4)))
                worker = envs.unwrapped._executor.submit(numba.get_num_threads).result()
                assert worker == 1
            finally:
                numba.set_num_threads(before)
        envs.close()
        runs.append(out)
    for a, b in zip(*runs, strict=True):
        for k in a[0]:
            np.testing.assert_array_equal(a[0][k], b[0][k])
        for x, y in zip(a[1:], b[1:], strict=True):
            np.testing.assert_array_equal(x, y)
