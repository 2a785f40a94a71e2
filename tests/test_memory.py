"""Many envs in one process: no interference, bounded memory over make/reset/close cycles."""

import gc

import gymnasium as gym
import numpy as np
import pytest

import sh_gym  # noqa: F401

psutil = pytest.importorskip("psutil")


def test_500_make_reset_close_cycles_grow_rss_less_than_50_mb():
    proc = psutil.Process()
    for _ in range(20):  # warm up caches and allocator pools
        env = gym.make("ShGym/NarrowGap-v1")
        env.reset(seed=0)
        env.close()
    gc.collect()
    before = proc.memory_info().rss
    for i in range(500):
        env = gym.make("ShGym/NarrowGap-v1")
        env.reset(seed=i)
        env.close()
    gc.collect()
    grown_mb = (proc.memory_info().rss - before) / 2**20
    assert grown_mb < 50.0, f"RSS grew {grown_mb:.1f} MB over 500 cycles"


def test_envs_in_one_process_do_not_interfere():
    a, b = gym.make("ShGym/NarrowGap-v1"), gym.make("ShGym/NarrowGap-v1")
    try:
        obs_a, _ = a.reset(seed=5)
        obs_b, _ = b.reset(seed=5)
        for _ in range(10):  # only a moves; b must stay where it is
            obs_a, *_ = a.step(np.array([1.0, 0, 0, 0], np.float32))
            obs_b, *_ = b.step(np.zeros(4, np.float32))
        assert obs_a["state"][0] > obs_b["state"][0] + 0.5
        ref = gym.make("ShGym/NarrowGap-v1")
        obs_r, _ = ref.reset(seed=5)
        for _ in range(10):
            obs_r, *_ = ref.step(np.zeros(4, np.float32))
        assert np.array_equal(obs_r["state"], obs_b["state"])
        ref.close()
    finally:
        a.close()
        b.close()
