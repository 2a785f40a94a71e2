"""The reference path, narrowest passage and traversability against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evaluation.field_metrics import ReferenceCache, add_field_metrics
from evaluation.metrics import EpisodeResult
from evaluation.shortest_path import GridConfig, compute_reference, segment_clear
from sh_gym.scenarios import Box, Cylinder

R_AGENT = 0.2


def test_empty_scene_is_the_straight_line_exactly():
    ref = compute_reference([], (1, 1, 1.5), (7, 3, 1.5), (0, 0, 0), (8, 4, 3), R_AGENT)
    assert ref.length_m == pytest.approx(math.hypot(6, 2), abs=1e-12)
    assert len(ref.path) == 2


def test_around_a_pillar_matches_the_tangent_arc_tangent_length():
    """A floor-to-ceiling cylinder of radius R on the line from start to goal, both d from
    its axis: the shortest path for radius r hugs the circle of radius rho = R + r:
    2 sqrt(d^2 - rho^2) + rho (pi - 2 arccos(rho / d))."""
    big, d = 1.0, 4.0
    rho = big + R_AGENT
    exact = 2 * math.sqrt(d * d - rho * rho) + rho * (math.pi - 2 * math.acos(rho / d))
    cyl = Cylinder(center=(0, 0, 2), radius=big, height=10.0)
    ref = compute_reference([cyl], (-d, 0, 1.5), (d, 0, 1.5), (-6, -4, 0), (6, 4, 3), R_AGENT)
    assert exact <= ref.length_m + 0.01  # collision-free: not shorter (1 cm check spacing)
    assert ref.length_m <= exact * 1.015  # and within 1.5 % of the exact length
    bounds = (np.array([-6, -4, 0.0]), np.array([6, 4, 3.0]))
    for a, b in zip(ref.path[:-1], ref.path[1:], strict=True):
        assert segment_clear([cyl], a, b, R_AGENT, bounds)
    # the straight line would not have been collision-free
    assert not segment_clear([cyl], (-d, 0, 1.5), (d, 0, 1.5), R_AGENT, bounds)


def test_wall_with_a_gap_gives_the_gap_as_narrowest_passage():
    """A wall across x = 5 with a 1.2 m gap centred on y = 0: the only way is through it."""
    wall = [
        Box(center=(5, -2.6, 1.5), half_extents=(0.2, 2.0, 1.5)),
        Box(center=(5, 2.6, 1.5), half_extents=(0.2, 2.0, 1.5)),
    ]
    ref = compute_reference(
        wall,
        (1, -1.5, 1.5),
        (9, -1.5, 1.5),
        (0, -4.6, 0),
        (10, 4.6, 3),
        R_AGENT,
        GridConfig(resolution_m=0.1),
    )
    # start and goal 1.5 m off the gap's axis: detour through the gap's lower edge at
    # y = -0.6 + r = -0.4: two straight legs from (1, -1.5) to (4.8, -0.4) ... (5.2, -0.4)
    leg = math.hypot(3.8, 1.1)
    assert ref.length_m == pytest.approx(2 * leg + 0.4, rel=0.01)
    # narrowest passage: the gap (lattice estimate, within one voxel below)
    assert 1.2 - 0.1 * math.sqrt(3) <= ref.gap_m <= 1.2 + 1e-9
    assert ref.relative_gap == pytest.approx(ref.gap_m / (2 * R_AGENT))


def test_closed_wall_has_no_path():
    wall = [Box(center=(5, 0, 1.5), half_extents=(0.2, 5.0, 3.0))]
    ref = compute_reference(wall, (1, 0, 1.5), (9, 0, 1.5), (0, -4, 0), (10, 4, 3), R_AGENT)
    assert math.isinf(ref.length_m) and ref.gap_m == 0.0


def test_traversability_of_an_empty_square_by_hand():
    """Bounds 2 x 2 m: four checkpoints, each by symmetry like (0.5, 0.5): rays E, N 1.5 m;
    W, S 0.5 m; NE 1.5 sqrt 2; NW, SE, SW 0.5 sqrt 2. Mean / (2 r)."""
    ref = compute_reference([], (0.5, 0.5, 1.0), (1.5, 1.5, 1.0), (0, 0, 0), (2, 2, 2), R_AGENT)
    mean = (1.5 + 1.5 + 0.5 + 0.5 + 1.5 * math.sqrt(2) + 3 * 0.5 * math.sqrt(2)) / 8
    assert ref.traversability == pytest.approx(mean / (2 * R_AGENT), rel=1e-9)
    # a checkpoint within 0.15 m of an obstacle scores 0
    post = Cylinder(center=(0.5, 0.5, 1.0), radius=0.4, height=2.0)
    ref2 = compute_reference(
        [post], (1.5, 0.3, 1.0), (1.5, 1.7, 1.0), (0, 0, 0), (2, 2, 2), R_AGENT
    )
    assert ref2.traversability < ref.traversability * 0.8


def _traj(pos, goal, tol=0.3):
    return {
        "pos": np.asarray(pos, float),
        "goal": np.asarray(goal, float),
        "goal_tolerance": np.float64(tol),
        "bounds_min": np.array([0.0, -3, 0]),
        "bounds_max": np.array([12.0, 3, 3]),
        "agent_radius": np.float64(R_AGENT),
        "obstacles_json": np.array("[]"),
        "plan_ms": np.array([1.0, 2.0, 3.0]),
    }


def test_field_metrics_of_a_straight_flight(tmp_path):
    line = np.linspace([1, 0, 1.5], [10.7, 0, 1.5], 50)  # stops at the goal's 0.3 m ball
    r = EpisodeResult("p", "S", 0, success=True, time_to_goal_s=5.0, path_length_m=9.7)
    r.trajectory = _traj(line, (11, 0, 1.5))
    cache = ReferenceCache(tmp_path / "ref.json")
    add_field_metrics(r, cache)
    assert r.shortest_path_m == pytest.approx(9.7)  # 10 m to the centre, less the tolerance
    assert r.optimality_factor == pytest.approx(1.0)
    assert r.avg_goal_velocity_mps == pytest.approx(9.7 / 5.0)
    assert r.mission_progress == 1.0 and r.plan_ms_mean == pytest.approx(2.0)
    half = EpisodeResult("p", "S", 1, success=False, timeout=True, path_length_m=4.85)
    half.trajectory = _traj(np.linspace([1, 0, 1.5], [5.85, 0, 1.5], 20), (11, 0, 1.5))
    add_field_metrics(half, ReferenceCache(tmp_path / "ref.json"))  # from the file: no field
    assert half.mission_progress == pytest.approx(0.5, abs=0.02)
    assert math.isnan(half.optimality_factor) and math.isnan(half.avg_goal_velocity_mps)
    assert (tmp_path / "ref.json").is_file()
