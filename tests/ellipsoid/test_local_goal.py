"""The shared lidar local-goal rule (planners.mpc.local_goal): synthetic scans, SH-MPC parity."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from planners.mpc.local_goal import LocalGoalConfig, ScanFreeDistances, local_goal
from planners.sh.sampling import fibonacci_sphere


def _ring(n=360):
    a = np.linspace(-np.pi, np.pi, n, endpoint=False)
    return np.stack([np.cos(a), np.sin(a), np.zeros(n)], 1)


def test_goal_in_free_space_is_kept():
    u = _ring()
    free = np.full(u.shape[0], 4.0)
    p, g = np.array([1.0, 2.0, 1.5]), np.array([4.0, 2.0, 1.5])
    assert np.array_equal(local_goal(p, g, u, free), g)


def test_blocked_goal_turns_towards_the_open_ray_at_the_goal_distance():
    """A wall 1 m ahead except an opening 30 deg to the left: the local goal keeps the
    goal's 10 m distance but points through the opening."""
    u = _ring()
    ang = np.degrees(np.arctan2(u[:, 1], u[:, 0]))
    free = np.where(np.abs(ang) < 60, 1.0, 4.0)
    free[np.abs(ang - 30) < 3] = 4.0
    p, g = np.zeros(3), np.array([10.0, 0.0, 0.0])
    lg = local_goal(p, g, u, free)
    assert np.linalg.norm(lg - p) == pytest.approx(10.0)
    heading = np.degrees(np.arctan2(lg[1], lg[0]))
    assert 27 <= heading <= 33


def test_goal_free_overrides_the_nearest_ray_and_degenerate_inputs():
    u = _ring()
    ahead = np.abs(np.degrees(np.arctan2(u[:, 1], u[:, 0]))) < 10
    free = np.where(ahead, 0.5, 1.0)
    p, g = np.zeros(3), np.array([3.0, 0.0, 0.0])
    assert not np.allclose(local_goal(p, g, u, free), g)  # 3 m > 0.5 m free: turned
    assert np.array_equal(local_goal(p, g, u, free, goal_free=5.0), g)  # region says inside
    assert np.array_equal(local_goal(g, g, u, free), g)  # on the goal
    assert np.array_equal(local_goal(p, g, np.zeros((0, 3)), np.zeros(0)), g)  # no rays
    with pytest.raises(ValueError, match="one free distance"):
        local_goal(p, g, u, free[:-1])


def test_config_validates():
    with pytest.raises(ValueError, match="scale"):
        LocalGoalConfig(scale=0.0)
    with pytest.raises(ValueError, match="margin_scale"):
        LocalGoalConfig(margin_scale=-0.1)
    with pytest.raises(ValueError, match="radius"):
        LocalGoalConfig(radius=-1.0)


def test_scan_free_distances_match_sh_free_space_and_are_rotation_invariant():
    """ScanFreeDistances is SHFreeSpace.free_distances' erosion + margin, body frame."""
    from planners.sh import SHFreeSpace

    dirs = fibonacci_sphere(600)
    rng = np.random.default_rng(3)
    ranges = np.where(rng.random(600) < 0.4, rng.uniform(0.6, 3.0, 600), 6.0)
    yaw = 0.7
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    scan = ScanFreeDistances(dirs, agent_radius=0.25, radius=4.2, margin_scale=2.0)
    u, free = scan(ranges, rot)
    fit = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25, margin_scale=2.0)
    ref = fit.free_distances(dirs, ranges, rot)
    np.testing.assert_allclose(u, ref.directions, atol=1e-12)
    np.testing.assert_allclose(free, ref.free, atol=1e-12)
    assert free.max() <= scan.cap + 1e-12 and free.min() >= 0.0


def test_reproduces_sh_mpc_local_goal():
    """Same answer as SHMPCPlanner._local_goal on the same region and scan (SH-MPC's code
    is not imported by the shared module; this pins that the two rules agree)."""
    from planners.sh import SHFreeSpace
    from planners.sh_mpc import SHMPCConfig, SHMPCPlanner

    dirs = fibonacci_sphere(800)
    rng = np.random.default_rng(5)
    fs = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25)
    cfg = SHMPCConfig()
    for trial in range(5):
        # a wall ahead (x = 1.2 m) with a hole at a random height / side
        t = np.where(dirs[:, 0] > 1e-3, 1.2 / np.maximum(dirs[:, 0], 1e-3), 9.0)
        hit = dirs * t[:, None]
        hole = np.linalg.norm(hit[:, 1:] - rng.uniform(-0.8, 0.8, 2), axis=1) < 0.5
        ranges = np.where((dirs[:, 0] > 1e-3) & ~hole & (t < 6.0), t, 6.0)
        region = fs.fit_directions(dirs, ranges)
        p0 = rng.uniform(-1, 1, 3)
        goal = p0 + np.array([8.0, rng.uniform(-1, 1), 0.0])
        ctx = SimpleNamespace(x0=np.concatenate([p0, np.zeros(3)]), goal=goal)
        ctx.parts = {"sh": region}
        # bounds=None: the shared rule has no flight bounds (SH-MPC clips its rays to them)
        fake = SimpleNamespace(config=cfg, sh_part=SimpleNamespace(name="sh"), bounds=None)
        expected = SHMPCPlanner._local_goal(fake, ctx)
        rel = goal - p0
        r_goal = float(np.asarray(region.radius((rel / np.linalg.norm(rel))[None])).ravel()[0])
        got = local_goal(
            p0,
            goal,
            region.scan.directions,
            region.scan.free,
            cfg.local_goal.scale,
            cfg.margins.constraint,
            goal_free=r_goal,
        )
        np.testing.assert_allclose(got, expected, atol=1e-12, err_msg=f"trial {trial}")
