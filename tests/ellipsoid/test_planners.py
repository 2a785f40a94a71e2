"""The ellipsoid baselines in closed loop on the real env (small here; full runs are slow).

The full acceptance numbers come from benchmarks/ellipsoid_baselines.py.
"""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
import planners  # noqa: E402
import sh_gym  # noqa: E402, F401
from planners.config import build_config  # noqa: E402
from planners.ellipsoid.geometry import required_gap_width  # noqa: E402
from planners.ellipsoid_mpc import DisjunctiveMPCConfig, EllipsoidMPCConfig  # noqa: E402

BASELINES = ("ellipsoid-disjunctive", "ellipsoid-mpc", "ellipsoid-tangent")
# 20% wider than the default baselines need: NarrowGap's 1 m pillars (half extents 0.5, 0.5,
# 4.0 m) inflated by the agent radius plus the shared margins (`EllipsoidPlanner`).
_CFG = planners.config_of("ellipsoid-mpc")
WIDE_GAP = 1.2 * required_gap_width(
    (0.5, 0.5, 4.0),
    0.2 + _CFG.margins.safety + _CFG.margins.constraint,
    _CFG.perception.inflation,
)


def _episode(env, planner, seed):
    obs, _ = env.reset(seed=seed)
    planner.reset()
    done = False
    while not done:
        action, _ = planner.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return info, bool(truncated and not terminated), obs


@pytest.fixture(scope="module")
def narrow_gap():
    env = gym.make("ShGym/NarrowGap-v1")
    env.reset(seed=0)
    yield env
    env.close()


def test_configs_validate():
    with pytest.raises(ValueError, match="max_obstacles"):
        build_config(EllipsoidMPCConfig, {"perception.max_obstacles": 0})
    with pytest.raises(ValueError, match="SourceKind"):
        build_config(EllipsoidMPCConfig, {"perception.kind": "sonar"})
    with pytest.raises(ValueError, match="alpha"):
        build_config(DisjunctiveMPCConfig, {"disjunctive.alpha": -1.0})
    with pytest.raises(ValueError, match="sigma"):
        build_config(DisjunctiveMPCConfig, {"disjunctive.sigma": np.eye(2)})
    assert (
        build_config(
            DisjunctiveMPCConfig, {"disjunctive.sigma": 0.01 * np.eye(3)}
        ).disjunctive.sigma[0][0]
        == 0.01
    )


@pytest.mark.parametrize("name", [*BASELINES, "halfspace-mpc"])
def test_registered_and_one_step(narrow_gap, name):
    planner = planners.make(name, narrow_gap)
    obs, _ = narrow_gap.reset(seed=0)
    action, state = planner.predict(obs)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1) and state is None
    rec = planner.last_record
    assert rec.success and rec.fallback == "none" and rec.info["n_ellipsoids"] == 2
    # 4 steps x (3 intermediate + knot), then the 4 braking samples (planners.mpc.problem)
    assert rec.solve_ms > 0 and rec.plan.shape == (16 + 4, 3)
    assert len(planner.last_ellipsoids) == 2


def test_lidar_source_sees_the_two_boxes(narrow_gap):
    planner = planners.make("ellipsoid-mpc", narrow_gap, **{"perception.kind": "lidar"})
    obs, _ = narrow_gap.reset(seed=0)
    for _ in range(5):
        obs, *_ = narrow_gap.step(planner.predict(obs)[0])
    ells = planner.last_ellipsoids
    assert len(ells) == 2
    ys = sorted(e.center[1] for e in ells)
    assert ys[0] < -0.5 and ys[1] > 0.5  # one cluster per box, not merged across the gap


@pytest.mark.parametrize("name", BASELINES)
def test_default_gap_is_not_passed_and_nothing_collides(name):
    """Seed 1, 12 s: every baseline ends stuck at the mouth of the gap (timeout), where
    the two inflated ellipsoids overlap (their lens at y = 0 starts at x ~ 5.52 m), no
    collision. (The full 30 s episodes on 10 seeds are the slow test below.)"""
    env = gym.make("ShGym/NarrowGap-v1", time_limit=12.0)
    env.reset(seed=0)
    info, timeout, obs = _episode(env, planners.make(name, env), seed=1)
    env.close()
    assert not info["collision"] and not info["is_success"] and timeout
    assert obs["state"][0] < 6.0 - 0.45  # not into the gap between the boxes


@pytest.mark.parametrize("seed", [3, 5])
@pytest.mark.parametrize("name", BASELINES)
def test_wide_gap_passed_on_a_seed(name, seed):
    """Seed 3 (start in line with a box, goal straight behind it): passes with the shared
    lidar local goal. Seed 5 starts behind the lower box, 0.5 m from the flight bound: the
    local goal's rays end at the bounds (before, a ray past the box's outer side read as
    free, and the tangent baseline parked against the invisible bound beside the box)."""
    env = gym.make("ShGym/NarrowGap-v1", gap_width=WIDE_GAP)
    env.reset(seed=0)
    info, _, _ = _episode(env, planners.make(name, env), seed=seed)
    env.close()
    assert info["is_success"] and not info["collision"]


def test_local_goal_turns_the_blocked_goal_and_can_be_switched_off(narrow_gap):
    """In line with a box, the goal straight behind it: once the box is within the radius
    of concern the cost pulls towards a local goal whose line of sight crosses the boxes'
    plane x = 6 m inside the gap, at the goal's distance; local_goal=False keeps the goal."""
    obs, _ = narrow_gap.reset(seed=0)
    goal = np.asarray(obs["goal"], float) + np.asarray(obs["state"][0:3], float)
    on = planners.make("ellipsoid-mpc", narrow_gap)
    for _ in range(16):  # about 2.4 m flown: the box face is ~3 m ahead
        obs, *_ = narrow_gap.step(on.predict(obs)[0])
    on.predict(obs)
    lg = np.array(on.last_record.info["local_goal"])
    p = np.asarray(obs["state"][0:3], float)
    assert np.linalg.norm(lg - p) == pytest.approx(np.linalg.norm(goal - p), rel=1e-6)
    y_at_boxes = p[1] + (6.0 - p[0]) / (lg[0] - p[0]) * (lg[1] - p[1])
    assert abs(y_at_boxes) < 0.45  # through the gap, not at the box in line with the goal
    assert abs(goal[1] - (-0.95)) < 0.06  # while the goal itself is behind that box
    off = planners.make("ellipsoid-mpc", narrow_gap, **{"local_goal.enabled": False})
    off.predict(obs)
    np.testing.assert_allclose(off.last_record.info["local_goal"], goal, atol=1e-9)
    with pytest.raises(ValueError, match="scale"):
        build_config(EllipsoidMPCConfig, {"local_goal.scale": 1.5})


# ---- the acceptance runs (slow; numbers in the report) -------------------------


@pytest.mark.slow
@pytest.mark.parametrize("name", BASELINES)
def test_default_gap_ten_seeds_fail_safely(name):
    env = gym.make("ShGym/NarrowGap-v1")
    env.reset(seed=0)
    planner = planners.make(name, env)
    runs = [_episode(env, planner, seed) for seed in range(10)]
    env.close()
    assert not any(info["collision"] or info["is_success"] for info, _, _ in runs)
    assert all(timeout for _, timeout, _ in runs)


@pytest.mark.slow
@pytest.mark.parametrize("name", BASELINES)
def test_wide_gap_ten_of_ten(name):
    env = gym.make("ShGym/NarrowGap-v1", gap_width=WIDE_GAP)
    env.reset(seed=0)
    planner = planners.make(name, env)
    results = [_episode(env, planner, seed)[0] for seed in range(10)]
    env.close()
    assert not any(r["collision"] for r in results)
    assert all(r["is_success"] for r in results)


@pytest.mark.slow
@pytest.mark.parametrize("name", BASELINES)
def test_forest_low_density(name):
    env = gym.make("ShGym/Forest-v1", density=0.1)
    env.reset(seed=0)
    planner = planners.make(name, env)
    results = [_episode(env, planner, seed)[0] for seed in range(20)]
    env.close()
    assert not any(r["collision"] for r in results)
    assert sum(r["is_success"] for r in results) >= 18
