"""Escape from an INFEASIBLE region: a drone already within the eroded radius of a
measured point backs away instead of stopping forever (issue 9's documented escape)."""

import dataclasses

import numpy as np
import pytest

from planners.config import build_config
from planners.mpc.constraints import box_exit_distance
from planners.mpc.fallback import Fallback
from planners.mpc.model import transition
from planners.sh import FitStatus, SHFreeSpace
from planners.sh_mpc import SHMPCConfig, SHMPCPlanner
from tests.mpc.test_planner import interface, lidar_dirs, observation, wall_ranges

START = np.array([0.0, 0.0, 1.0])
X_WALL = 0.22  # centre 0.22 m from the wall: clear of the 0.2 m body, inside the 0.25 m erosion


def test_escape_direction_points_away_from_the_intruding_wall():
    est = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25)
    region = est.fit_directions(lidar_dirs(), wall_ranges(START, X_WALL))
    assert region.status is FitStatus.INFEASIBLE and region.scan is not None
    direction, free = est.escape_direction(region.scan)
    assert direction is not None and free > 0.5
    assert direction[0] < -0.5  # backs away from the wall at +x
    assert np.isclose(np.linalg.norm(direction), 1.0)


def test_surrounded_has_no_escape():
    est = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25)
    region = est.fit_directions(lidar_dirs(), np.full(len(lidar_dirs()), 0.1))
    assert region.status is FitStatus.INFEASIBLE
    assert est.escape_direction(region.scan) == (None, 0.0)


def test_planner_escapes_without_solving_and_reports_the_region():
    planner = SHMPCPlanner(interface())
    calls = []
    solve = planner.solver.solve
    planner.solver.solve = lambda *a, **k: calls.append(1) or solve(*a, **k)
    obs = observation(START, np.zeros(3), [6.0, 0.0, 1.0], wall_ranges(START, X_WALL))
    action, _ = planner.predict(obs)
    rec = planner.last_record
    assert rec.fallback == Fallback.ESCAPE.value and not rec.success and not calls
    assert rec.info["region_status"] == "infeasible" and rec.info["region_n_infeasible"] > 0
    assert rec.command[0] < 0 and np.isclose(np.linalg.norm(rec.command), 0.3)
    assert np.all(np.abs(action) <= 1.0)


def fly(planner, steps: int = 80, goal=(0.0, 3.0, 1.0)):
    """Closed loop on the exact closed-loop model next to the plane x = X_WALL."""
    it = planner.interface
    A, B = transition(it.closed_loop.k, it.closed_loop.tau, it.decision_dt)
    x = np.concatenate([START, np.zeros(3)])
    xs, fallbacks = [x.copy()], []
    for _ in range(steps):
        obs = observation(x[:3], x[3:], goal, wall_ranges(x[:3], X_WALL))
        action, _ = planner.predict(obs)
        fallbacks.append(planner.last_record.fallback)
        u = action[:3] * it.action_scaling.v_max
        x = A @ x + B @ u
        xs.append(x.copy())
    return np.array(xs), fallbacks


@pytest.mark.parametrize("escape", [True, False])
def test_escape_unsticks_the_drone_and_it_reaches_the_goal(escape):
    # the static region's escape, so without tracks: on this synthetic scan (a coarse ray
    # set against an endless wall) the tracker reads a flat 9-point piece of the wall,
    # whose ray pattern slides with the drone, as moving at the drone's speed, and the
    # drone arrives a few steps later (a known phantom, docs/status.md)
    cfg = build_config(SHMPCConfig, {"escape.enabled": escape, "tracks.enabled": False})
    planner = SHMPCPlanner(interface(), cfg)
    xs, fallbacks = fly(planner)
    gap = X_WALL - xs[:, 0]  # centre-to-wall distance
    assert np.all(gap > 0.2)  # never touches the wall with the 0.2 m body
    reached = np.linalg.norm(xs[-1, :3] - [0.0, 3.0, 1.0]) < 0.3
    if escape:
        assert fallbacks[0] == Fallback.ESCAPE.value
        assert Fallback.NONE.value in fallbacks  # the MPC takes over once clear
        assert reached
    else:  # the old behaviour: stop, and stay stopped
        assert set(fallbacks) == {Fallback.STOP.value} and not reached


def test_escape_stays_inside_the_flight_bounds():
    # Backing straight away from the wall (-x) runs into the bounds 0.25 m behind the drone
    # (bounds_min x = -0.5 m, less the 0.2 m body and the 0.05 m bounds margin).
    boxed = SHMPCPlanner(dataclasses.replace(interface(), bounds_min=(-0.5, -20.0, 0.0)))
    lo, hi = boxed.bounds.box(boxed.interface)
    xs, fallbacks = fly(boxed)
    assert fallbacks[0] == Fallback.ESCAPE.value
    assert np.all(xs[:, :3] >= lo - 1e-6) and np.all(xs[:, :3] <= hi + 1e-6)
    assert np.all(X_WALL - xs[:, 0] > 0.2)  # and never touches the wall
    # Boxed in on every side but the wall's (5 cm of room less than the stopping distance):
    # no qualifying direction, so it stops rather than leave.
    box = {"bounds_min": (-0.3, -0.3, 0.7), "bounds_max": (20.0, 0.3, 1.3)}
    tight = SHMPCPlanner(dataclasses.replace(interface(), **box))
    obs = observation(START, np.zeros(3), [6.0, 0.0, 1.0], wall_ranges(START, X_WALL))
    tight.predict(obs)
    assert tight.last_record.info["escape_direction"] is None
    assert np.allclose(tight.last_record.command, 0.0)
    # With moving obstacles assumed, stopping is not safe: it leaves the bounds instead.
    moving = SHMPCPlanner(
        dataclasses.replace(interface(), **box), build_config(SHMPCConfig, {"moving.speed": 0.8})
    )
    moving.predict(obs)
    rec = moving.last_record
    assert rec.info["escape_leaves_bounds"] is True
    assert rec.command[0] < 0  # still away from the wall


def test_box_exit_distance():
    lo, hi = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, 4.0])
    dirs = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0], [np.sqrt(0.5), np.sqrt(0.5), 0]])
    np.testing.assert_allclose(
        box_exit_distance([0.0, 0.0, 1.0], dirs, lo, hi), [1.0, 2.0, 3.0, np.sqrt(2.0)]
    )
    # Already beyond hi in x: further out gives 0, back in is measured to the far side.
    out = box_exit_distance([1.5, 0.0, 1.0], np.array([[1.0, 0, 0], [-1.0, 0, 0]]), lo, hi)
    np.testing.assert_allclose(out, [0.0, 2.5])
