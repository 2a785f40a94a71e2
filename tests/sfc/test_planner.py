"""SFC-MPC in the PyBullet env (the simulator is the plant): a wide gap, open space, an escape."""

from __future__ import annotations

import sys

import numpy as np
import pytest

pytest.importorskip("pydecomp")
gym = pytest.importorskip("gymnasium")
import planners  # noqa: E402
import sh_gym  # noqa: E402, F401
from planners.sfc_mpc import SFCMPCConfig  # noqa: E402


def rollout(env, planner, obs):
    planner.reset()
    done, info = False, {}
    while not done:
        obs, _, terminated, truncated, info = env.step(planner.predict(obs)[0])
        done = terminated or truncated
    return info


OPEN = {
    "name": "open_space",
    "bounds": {"min": [-2.0, -4.0, 0.0], "max": [12.0, 4.0, 4.0]},
    "start": {"position": [0.0, 0.0, 1.5], "yaw": 0.0},
    "goal": {"position": [10.0, 1.0, 2.0], "tolerance": 0.3},
    "time_limit": 20.0,
    "obstacles": [],
}

WALL_START = {  # tests/mpc/test_closed_loop.py's: the centre starts 0.22 m from a wall
    "name": "wall_start",
    "bounds": {"min": [-3.0, -3.0, 0.0], "max": [3.0, 6.0, 3.0]},
    "start": {"position": [0.0, 0.0, 1.5], "yaw": 0.0},
    "goal": {"position": [0.0, 4.0, 1.5], "tolerance": 0.3},
    "time_limit": 15.0,
    "obstacles": [
        {"type": "box", "center": [0.72, 1.0, 1.5], "half_extents": [0.5, 2.0, 1.5], "yaw": 0.0}
    ],
}

# The issue-16 sweep's one collision (docs/bench/sfc_sweep/forest31.md): the planner as it
# was (no braking room, no sampling margin), and with the braking room alone.
FOREST31_BEFORE = {"sfc.braking_time": 0.0, "sfc.margin_scale": 0.0}
BRAKING_ONLY = {"sfc.margin_scale": 0.0}


def test_config_validates_naming_the_field():
    for key, value in [
        ("margins.safety", -0.1),
        ("margins.constraint", np.nan),
        ("sfc.max_faces", 3),
        ("sfc.min_seed_length", 0.0),
        ("escape.speed", 0.0),
        ("sfc.region_radius", -1.0),
        ("sfc.braking_time", -0.1),
        ("sfc.margin_scale", -1.0),
    ]:
        with pytest.raises(ValueError, match=key.split(".")[1]):
            planners.config_of("sfc-mpc", **{key: value})
    with pytest.raises(planners.ConfigError, match="sfc.max_faces"):
        planners.config_of("sfc-mpc", max_faces=40)  # a section's key needs its section
    cfg = planners.config_of("sfc-mpc", **{"sfc.max_faces": 40})
    assert isinstance(cfg, SFCMPCConfig) and cfg.sfc.max_faces == 40
    assert cfg.margins.safety == cfg.margins.constraint == 0.05  # SH-MPC's margins


def test_one_step_plan_stays_inside_the_polytope_by_the_margin():
    env = gym.make("ShGym/NarrowGap-v1")
    obs, _ = env.reset(seed=0)
    planner = planners.make("sfc-mpc", env)
    planner.predict(obs)
    rec, poly = planner.last_record, planner.last_polytope
    env.close()
    assert rec.success and rec.fallback == "none" and rec.info["region_status"] == "ok"
    assert rec.info["polytope_faces"] == poly.n_faces > 0 and rec.plan.shape == (
        len(planner.problem.sample_times),
        3,
    )
    assert np.all(poly.slack(rec.plan) >= 0.05 - 1e-4)  # A p <= b - constraint_margin
    p0 = np.asarray(obs["state"][0:3], dtype=float)
    assert np.allclose(planner.last_seed[0], p0) and poly.contains(p0[None])[0]
    assert np.linalg.norm(planner.last_seed[1] - p0) > 0.5


def test_wide_gap_passes():
    """A 1.5 m gap between 1 m boxes (the ellipsoids need 1.13 m): through, no collision."""
    env = gym.make("ShGym/NarrowGap-v1", gap_width=1.5)
    obs, _ = env.reset(seed=0)
    planner = planners.make("sfc-mpc", env)
    info = rollout(env, planner, obs)
    env.close()
    assert info["is_success"] and not info["collision"], info
    faces = [r.info["polytope_faces"] for r in planner.records]
    assert max(faces) <= planner.config.sfc.max_faces
    assert all(r.info["region_status"] == "ok" for r in planner.records)


def test_infeasible_steps_skip_the_solver_chain_and_the_checked_fallback_flies():
    """A 0.6 m gap between 0.6 m boxes (no slack for the centre), with the planner as it was
    before the Forest-31 fix (no braking room: faces 5 cm from a drone flying into them; no
    sampling margin): some steps' MPC is infeasible; the LP screen proves it after
    the failed SQP (no cold retry, no Ipopt), the re-checked plan tail flies, and the drone
    passes without a collision. (With the braking room the MPC stays feasible there and
    the drone stops short of the gap: below sfc-mpc's gap threshold.)"""
    env = gym.make("ShGym/NarrowGap-v1", gap_width=0.6, box_width=0.6)
    obs, _ = env.reset(seed=0)
    planner = planners.make("sfc-mpc", env, **FOREST31_BEFORE)
    info = rollout(env, planner, obs)
    env.close()
    assert not info["collision"] and info["is_success"], info
    screened = [r for r in planner.records if r.status.endswith("| infeasible")]
    assert len(screened) >= 3
    for r in screened:
        assert r.status.count("|") == 1  # the SQP attempt, then the screen: nothing else
        assert r.fallback in ("plan-tail", "stop") and r.info["fallback_checked"] != "none"
    failed = [r for r in planner.records if not r.success and r.status != "skipped"]
    assert len(screened) >= 0.6 * len(failed)


def test_forest_31_flies_through_with_every_solve_feasible():
    """Forest seed 31: from step 34 a repaired face sat 5 cm from the drone flying into it at
    up to 1.2 m/s, so every MPC was infeasible (16 steps), the stale plan tail flew and the
    drone hit a tree. With the braking room (alone, to isolate it) every step's MPC solves
    and the drone gets through; without it (the same scene and seed) it collides again."""
    env = gym.make("ShGym/Forest-v1")
    try:
        obs, _ = env.reset(seed=31)
        planner = planners.make("sfc-mpc", env, **BRAKING_ONLY)
        info = rollout(env, planner, obs)
        assert info["is_success"] and not info["collision"], info
        assert all(r.success for r in planner.records)  # no fallback flew
        obs, _ = env.reset(seed=31)
        before = planners.make("sfc-mpc", env, **FOREST31_BEFORE)
        info = rollout(env, before, obs)
        assert info["collision"], info
        assert sum(not r.success for r in before.records) >= 10
    finally:
        env.close()


def plan_intrusions(seed: int, **config) -> tuple[int, float]:
    """Fly Forest `seed`; (accepted plans with a sample nearer a real tree than the
    inflation radius (agent radius + margins.safety), the smallest such clearance - R in m)."""
    env = gym.make("ShGym/Forest-v1")
    try:
        obs, _ = env.reset(seed=seed)
        trees = env.unwrapped.planner_interface().obstacles
        planner = planners.make("sfc-mpc", env, **config)
        planner.reset()
        n, worst, done = 0, np.inf, False
        while not done:
            action = planner.predict(obs)[0]
            rec = planner.last_record
            if rec.success and rec.plan is not None:
                plan = np.asarray(rec.plan)
                gap = np.min([t.signed_distance(plan) for t in trees]) - planner.inflation
                n, worst = n + int(gap < 0), min(worst, float(gap))
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    finally:
        env.close()
    return n, worst


def test_plans_keep_the_real_trees_outside_the_inflation_radius():
    """The sampling margin (`sfc.margin_scale`, SH-MPC's angular-resolution margin): along
    Forest seed 2 no accepted plan comes nearer a real tree than agent radius + safety
    margin. Without it the plans, 0.30 m from every hit, reach to 0.05 m of the trees'
    real surfaces: the gaps between rays at 2-4 m."""
    n, worst = plan_intrusions(2)
    assert n == 0, (n, worst)
    n, worst = plan_intrusions(2, **{"sfc.margin_scale": 0.0})
    assert n >= 3 and worst < -0.1, (n, worst)


def test_seed_respects_the_flight_bounds_the_lidar_cannot_see():
    """Seed 1, 1.2 m boxes, 1.5 m gap: the start is in line with a box whose outer face the
    bounds touch; the local goal points round the outside (open to the lidar, closed by the
    bounds). Seeded that way the polytope left out the gap and the drone stayed stuck."""
    env = gym.make("ShGym/NarrowGap-v1", gap_width=1.5, box_width=1.2)
    obs, _ = env.reset(seed=1)
    planner = planners.make("sfc-mpc", env)
    info = rollout(env, planner, obs)
    env.close()
    assert info["is_success"] and not info["collision"], info


def test_open_space_passes():
    env = gym.make("ShGym/Scenario-v1", scenario=OPEN)
    obs, _ = env.reset(seed=0)
    planner = planners.make("sfc-mpc", env)
    info = rollout(env, planner, obs)
    env.close()
    assert info["is_success"] and not info["collision"], info
    assert info["sim_time"] < 10.0  # 10 m at about v_max, not crawling
    assert {r.info["region_status"] for r in planner.records} <= {"ok", "empty"}


def test_start_inside_the_inflation_radius_escapes_then_reaches_the_goal():
    env = gym.make("ShGym/Scenario-v1", scenario=WALL_START)
    obs, _ = env.reset(seed=0)
    planner = planners.make("sfc-mpc", env)
    info = rollout(env, planner, obs)
    env.close()
    first = planner.records[0]
    assert first.fallback == "escape" and first.info["region_status"] == "infeasible"
    assert first.command[0] < 0  # away from the wall
    assert info["is_success"] and not info["collision"], info


def test_registered_and_missing_pydecomp_names_the_extra(monkeypatch):
    assert "sfc-mpc" in planners.registered() and "sfc-mpc" in planners.distinct()
    env = gym.make("ShGym/NarrowGap-v1")
    monkeypatch.setitem(sys.modules, "pydecomp", None)
    with pytest.raises(ImportError, match=r"sh-gym\[sfc\]"):
        planners.make("sfc-mpc", env)
    env.close()


@pytest.mark.parametrize("fault", ["noise_10cm", "all_no_hit", "all_min_range", "nan_inf"])
def test_faulty_lidar_never_raises_and_is_recorded(fault):
    """`sh_gym.wrappers.LidarFaults` as in tests/robustness: finite actions, and a scan of 5 cm
    all round (inside the body) gives no polytope and no motion."""
    from tests.robustness.test_sensor_faults import FALLBACKS, FAULTS, _fly

    records, _ = _fly("sfc-mpc", FAULTS[fault])
    for rec in records:
        assert rec.fallback in FALLBACKS and rec.status and np.all(np.isfinite(rec.command))
    status = {r.info["region_status"] for r in records}
    if fault == "all_min_range":
        assert status == {"infeasible"} and all(np.allclose(r.command, 0) for r in records)
    else:
        assert status <= {"ok", "empty"} and any(r.success for r in records)


def test_polytope_region_margin_is_the_smallest_slack_and_the_monitor_records_it():
    """`PolytopeConstraint.region_margin` (m): min over faces of b - A p from the MPC's
    parameters (padding inactive); the safety monitor records it for sfc-mpc (it was NaN)."""
    from planners.mpc.monitor import region_margin
    from planners.sfc.constraint import PolytopeConstraint
    from planners.sfc.polytope import DecompStatus, SafePolytope

    A = np.vstack([np.eye(3), -np.eye(3)])
    center = np.array([1.0, 2.0, 3.0])
    cube = SafePolytope(A, A @ center + 0.5, center, DecompStatus.OK)
    factory = PolytopeConstraint(max_faces=20, margin=0.05)
    ctx = type("Ctx", (), {"parts": {"sfc": type("P", (), {"polytope": cube})()}})()
    theta = factory.numeric_parameters(ctx)
    assert factory.region_margin(theta, center) == pytest.approx(0.5)
    assert factory.region_margin(theta, center + [0.4, 0.1, 0.0]) == pytest.approx(0.1)
    assert factory.region_margin(theta, center + [0.0, 0.0, -0.7]) == pytest.approx(-0.2)
    sl = [slice(0, factory.n_parameters)]
    assert region_margin([factory], sl, theta, center + [0.2, 0.0, 0.0]) == pytest.approx(0.3)

    env = gym.make("ShGym/NarrowGap-v1")
    obs, _ = env.reset(seed=0)
    planner = planners.make("sfc-mpc", env)
    planner.reset()
    for _ in range(8):
        obs, *_ = env.step(planner.predict(obs)[0])
    env.close()
    margins = np.array([r.monitor_margin for r in planner.records[1:]])
    assert np.all(np.isfinite(margins)) and np.all(margins > 0), margins
    assert np.all(margins < planner.radius)  # a real face, not a padded row
