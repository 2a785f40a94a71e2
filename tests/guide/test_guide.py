"""Pure tests of the guided local goal and of the guide's replanning, without a simulator."""

import numpy as np
import pytest

from planners.guide import Guide, GuideConfig, carrot, guided_local_goal, ray_radius


def sphere(r):
    return lambda u: np.full(len(u), r)


def test_farthest_path_point_inside_the_region_keeps_the_goals_distance():
    path = np.array([[1, 0, 0], [2, 0, 0], [2, 1, 0], [2, 2, 0], [1, 3, 0], [0, 4, 0]], float)
    goal = np.array([0.0, 4.0, 0.0])
    lg = guided_local_goal(np.zeros(3), goal, path, sphere(2.5), margin=0.05)
    # |(2,2)| = 2.83 > 2.45: the last point inside is (2,1); pushed out to |goal| = 4
    assert lg.index == 2 and lg.point.tolist() == [2.0, 1.0, 0.0]
    assert lg.goal == pytest.approx(4.0 * np.array([2.0, 1.0, 0.0]) / np.sqrt(5.0))


def test_the_goal_itself_when_the_whole_path_is_inside():
    path = np.array([[0.5, 0, 0], [1.0, 0, 0], [1.5, 0, 0]])
    lg = guided_local_goal(np.zeros(3), path[-1], path, sphere(3.0))
    assert np.array_equal(lg.goal, path[-1]) and lg.index == 2


def test_none_when_no_path_point_is_inside_and_an_anisotropic_ray_radius():
    path = np.array([[3.0, 0, 0], [4.0, 0, 0]])
    assert guided_local_goal(np.zeros(3), path[-1], path, sphere(1.0)) is None
    assert guided_local_goal(np.zeros(3), path[-1], np.zeros((0, 3)), sphere(9.0)) is None
    dirs = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, -1.0, 0]])
    radius = ray_radius(dirs, np.array([0.5, 5.0, 5.0, 5.0]))  # blocked ahead, open left
    path = np.array([[1.0, 0, 0], [1.0, 1.0, 0], [0.2, 3.0, 0]])
    lg = guided_local_goal(np.zeros(3), np.array([4.0, 0, 0]), path, radius)
    # (1,0) is beyond the 0.5 m ahead; (1,1) is nearest the +x ray (a tie goes to the first)
    # so also outside; (0.2, 3) is nearest +y (5 m free): chosen, at the goal's distance 4
    assert lg.index == 2
    assert lg.goal == pytest.approx(4.0 * np.array([0.2, 3.0, 0]) / np.hypot(0.2, 3.0))


def wall_points(x, y0, y1, z0=0.0, z1=3.0, step=0.1):
    ys, zs = np.meshgrid(np.arange(y0, y1 + 1e-9, step), np.arange(z0, z1 + 1e-9, step))
    return np.stack([np.full(ys.size, x), ys.ravel(), zs.ravel()], axis=1)


def test_the_guide_goes_round_a_u_trap_and_replans_when_blocked():
    lo, hi = (-2.0, -6.0, 0.0), (14.0, 6.0, 3.0)
    guide = Guide(0.2, GuideConfig(replan_every=50))
    p0, goal = np.array([0.0, 0.0, 1.5]), np.array([12.0, 0.0, 1.5])
    first = guide.step(p0, np.zeros((1, 3)), np.array([False]), goal, lo, hi)
    assert first.reason == "volume" and first.replanned
    assert np.abs(first.path[:, 1]).max() < 0.2  # nothing seen: straight at the goal
    arms = [
        np.stack([xs.ravel(), np.full(xs.size, y), zs.ravel()], axis=1)
        for y in (2.15, -2.15)
        for xs, zs in [np.meshgrid(np.arange(4.0, 7.0, 0.1), np.arange(0.0, 3.0, 0.1))]
    ]
    trap = np.vstack([wall_points(7.0, -2.3, 2.3), *arms])  # a U, floor to ceiling
    step = guide.step(p0, trap - p0, np.ones(len(trap), bool), goal, lo, hi)
    assert step.reason == "blocked" and step.new_occupied > 0
    path = step.path
    assert len(path) > 0 and np.abs(path[:, 1]).max() > 2.3  # round the outside of an arm
    occupied = guide.map.occupied
    cells = np.stack(np.unravel_index(guide.path_cells, guide.map.shape), axis=1)
    assert not occupied[tuple(cells.T)].any()
    again = guide.step(p0, np.zeros((1, 3)), np.array([False]), goal, lo, hi)
    assert not again.replanned  # nothing new: the successor field still serves
    guide.reset()
    assert not guide.map.occupied.any() and guide.field is None


def test_a_path_point_too_close_aims_at_the_carrot_along_the_path():
    path = np.array([[0.2, 0, 0], [0.4, 0, 0], [0.4, 3.0, 0], [4.4, 3.0, 0]])
    goal = path[-1]
    lg = guided_local_goal(np.zeros(3), goal, path, sphere(0.5), min_reach=0.5, carrot_distance=1.4)
    # (0.4, 0) is the last point inside, 0.4 m < 0.5 m away: aim 1.4 m along, at (0.4, 1.2)
    assert lg.index == -1 and lg.point == pytest.approx([0.4, 1.2, 0.0])
    far = np.linalg.norm(goal)
    assert lg.goal == pytest.approx(far * np.array([0.4, 1.2, 0.0]) / np.hypot(0.4, 1.2))
    assert guided_local_goal(np.zeros(3), goal, path, sphere(0.5), min_reach=0.3).index == 1
    assert carrot(path, 1.4) == pytest.approx([0.4, 1.2, 0.0])  # 0.2 m along x, then 1.2 m up
    assert carrot(path, 99.0) == pytest.approx(goal)
    assert carrot(np.zeros((0, 3)), 1.0) is None
