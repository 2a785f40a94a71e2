"""Sensor faults (issues 9 and 15): lidar noise, dropout, blind or saturated scans, NaN/inf.

The faults come from `sh_gym.wrappers.LidarFaults` on the real env. SH-MPC flies whole
episodes in the simulator with 10 cm noise, 30 % dropout and NaN bursts switched on
mid-flight once it flies toward an obstacle within 2 m (`evaluation.faults`), on
NarrowGap, Window, Forest, Clutter and Corridor: no collision, no exception, and the NaN
bursts visible in the records. A lidar-fed ellipsoid baseline flies a few steps under
each whole-episode fault; the SH estimator is also fed the corrupted scans directly.
Nothing may raise, every action must be finite and in [-1, 1], and the planner's step
record must say what happened.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import planners
import sh_gym  # noqa: F401  (registers the ShGym ids)
from evaluation.faults import FaultKind, FaultSpec, faulty_factory
from evaluation.metrics import StuckRule
from evaluation.rollout import RolloutConfig, run_episode
from planners.mpc.fallback import Fallback
from planners.sh import FitStatus, SHFreeSpace
from sh_gym.wrappers import LidarFaults

STEPS = 5
FAULTS = {
    "noise_10cm": dict(noise_std=0.10),
    "dropout_30pc": dict(dropout=0.30),
    "all_no_hit": dict(mode="all_no_hit"),
    "all_min_range": dict(mode="all_min_range"),
    "nan_inf": dict(nan_fraction=0.2, inf_fraction=0.1),
}
FALLBACKS = {f.value for f in Fallback}


def _fly(planner_name: str, fault: dict, **config):
    env = LidarFaults(gym.make("ShGym/NarrowGap-v1"), seed=7, **fault)
    try:
        obs, _ = env.reset(seed=0)
        planner = planners.make(planner_name, env, **config)
        records, scans = [], []
        for _ in range(STEPS):
            scans.append(obs["lidar"].copy())
            action, _ = planner.predict(obs)
            action = np.asarray(action)
            assert action.shape == (4,) and np.all(np.isfinite(action))
            assert np.all(np.abs(action) <= 1.0)
            records.append(planner.last_record)
            obs, _, terminated, truncated, info = env.step(action)
            assert not info["collision"]
            if terminated or truncated:
                break
        return records, scans
    finally:
        env.close()


def test_wrapper_faults_are_seeded_and_do_what_they_say():
    env = gym.make("ShGym/NarrowGap-v1")
    try:
        clean, _ = env.reset(seed=0)
        rmax, rmin = LidarFaults(env).max_range, LidarFaults(env).min_range
        hit = clean["lidar"] < rmax
        assert hit.any() and (~hit).any()
        a = LidarFaults(env, noise_std=0.1, dropout=0.3, nan_fraction=0.1, seed=3)
        b = LidarFaults(env, noise_std=0.1, dropout=0.3, nan_fraction=0.1, seed=3)
        np.testing.assert_array_equal(a.corrupt(clean["lidar"]), b.corrupt(clean["lidar"]))
        noisy = LidarFaults(env, noise_std=0.1, seed=0).corrupt(clean["lidar"])
        assert np.all(noisy[~hit] == rmax)  # noise only on hits
        assert 0.05 < np.std(noisy[hit] - clean["lidar"][hit]) < 0.15
        dropped = LidarFaults(env, dropout=0.3, seed=0).corrupt(clean["lidar"])
        frac = np.mean(dropped[hit] == rmax)
        assert 0.2 < frac < 0.4
        assert np.all(LidarFaults(env, mode="all_no_hit").corrupt(clean["lidar"]) == rmax)
        assert np.all(LidarFaults(env, mode="all_min_range").corrupt(clean["lidar"]) == rmin)
        bad = LidarFaults(env, nan_fraction=0.2, inf_fraction=0.1, seed=0).corrupt(clean["lidar"])
        assert 0.1 < np.isnan(bad).mean() < 0.3 and 0.03 < np.isposinf(bad).mean() < 0.2
        # the env's own randomness is untouched: same seed, same clean episode
        w = LidarFaults(env, noise_std=0.1, seed=1)
        obs, _ = w.reset(seed=0)
        np.testing.assert_array_equal(obs["state"], clean["state"])
        assert not np.array_equal(obs["lidar"], clean["lidar"])
    finally:
        env.close()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(noise_std=-0.1), "noise_std"),
        (dict(noise_std=float("nan")), "noise_std"),
        (dict(dropout=1.5), "dropout"),
        (dict(nan_fraction=-0.1), "nan_fraction"),
        (dict(mode="sideways"), "mode"),
    ],
)
def test_wrapper_rejects_bad_settings(kwargs, match):
    env = gym.make("ShGym/NarrowGap-v1")
    try:
        with pytest.raises(ValueError, match=match):
            LidarFaults(env, **kwargs)
    finally:
        env.close()


BUILT: dict[str, object] = {}
LIDAR_FAULT = "test-sh-mpc+lidar"
if LIDAR_FAULT not in planners.registered():
    _make = faulty_factory("sh-mpc", FaultSpec(FaultKind.LIDAR))

    def _spy(env, **config):
        BUILT[LIDAR_FAULT] = _make(env, **config)
        return BUILT[LIDAR_FAULT]

    planners.register(LIDAR_FAULT, _spy)


@pytest.mark.parametrize(
    "scenario, seed",
    [("NarrowGap", 0), ("Window", 0), ("Forest", 1), ("Clutter", 0), ("Corridor", 0)],
)
def test_sh_mpc_with_lidar_faults_switched_on_near_obstacles(scenario, seed):
    cfg = RolloutConfig(time_limit_s=6.0, stuck=StuckRule(window_s=3.0), reuse=False)
    r = run_episode(scenario, LIDAR_FAULT, seed=seed, config=cfg)
    planner = BUILT[LIDAR_FAULT]
    k = planner.active_from
    assert k is not None and r.steps > k + 10  # it flew on under the faults
    assert not r.collision and r.error == "" and r.min_clearance_m > 0.0
    actions = r.trajectory["action"]
    assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)
    before, after = planner.records[:k], planner.records[k:]
    assert all(rec.info["lidar_n_nonfinite"] == 0 for rec in before)
    bursts = [rec for rec in after if rec.info["lidar_n_nonfinite"] > 0]
    statuses = [rec.info["region_status"] for rec in bursts]
    # NaN rays are dropped and reported; a noisy point inside the erosion makes it infeasible
    assert "degenerate" in statuses and set(statuses) <= {"degenerate", "infeasible"}
    for rec in after:
        assert rec.fallback in FALLBACKS and rec.status and np.all(np.isfinite(rec.command))


@pytest.mark.parametrize("fault", FAULTS)
def test_lidar_ellipsoid_baseline_survives_and_records(fault):
    records, _ = _fly("ellipsoid-tangent", FAULTS[fault], **{"perception.kind": "lidar"})
    for rec in records:
        assert rec.fallback in FALLBACKS and rec.status
        assert np.all(np.isfinite(rec.command))
        assert (rec.info["lidar_n_nonfinite"] > 0) == (fault == "nan_inf")
    if fault == "all_no_hit":
        assert all(r.info["n_ellipsoids"] == 0 and r.success for r in records)
    if fault == "all_min_range":  # a cluster around the drone itself: it must not fly
        assert all(r.info["n_ellipsoids"] >= 1 for r in records)
        assert all(np.linalg.norm(r.command) < 0.3 for r in records)


@pytest.fixture(scope="module")
def clean_scan():
    env = gym.make("ShGym/NarrowGap-v1")
    obs, _ = env.reset(seed=0)
    yield obs["lidar"].copy(), env.unwrapped.planner_interface().lidar, env
    env.close()


EXPECTED_FIT = {
    "noise_10cm": {FitStatus.OK},
    "dropout_30pc": {FitStatus.OK},
    "all_no_hit": {FitStatus.OK},
    "all_min_range": {FitStatus.INFEASIBLE},
    "nan_inf": {FitStatus.DEGENERATE},
}


@pytest.mark.parametrize("fault", FAULTS)
def test_sh_free_space_on_faulty_clouds(fault, clean_scan):
    ranges, lidar, env = clean_scan
    wrapper = LidarFaults(env, seed=11, **FAULTS[fault])
    bad = wrapper.corrupt(ranges)
    est = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25)
    region = est.fit_directions(lidar.directions, bad)
    assert isinstance(region.status, FitStatus)
    assert region.status in EXPECTED_FIT[fault], region.status
    assert np.all(np.isfinite(region.coefficients))
    if region.status is FitStatus.OK:
        assert region.n_invalid == 0
    if fault == "nan_inf":
        assert region.n_invalid == int(np.count_nonzero(~np.isfinite(bad)))
    if region.status is FitStatus.INFEASIBLE:
        assert region.n_infeasible == len(bad) and np.all(region.coefficients == 0.0)
