"""Pure tests of the voxel map and the grid search, against hand-computed cases."""

import math

import numpy as np
import pytest

from planners.guide import GridSearch, VoxelMap, VoxelMapConfig, cell_costs


def test_hits_mark_their_cell_and_out_of_volume_hits_are_dropped():
    m = VoxelMap((0, 0, 0), (2, 1, 1), VoxelMapConfig(resolution=0.5))
    assert m.shape == (4, 2, 2) and m.counts.nbytes == 16 * 2  # memory fixed by the volume
    pts = np.array([[0.6, 0.2, 0.7], [5.0, 0.2, 0.2], [1.9, 0.9, 0.1], [0.1, 0.1, 0.1]])
    new = m.update((0.0, 0.0, 0.0), pts, np.array([True, True, True, False]))
    assert new == 2
    occ = m.occupied
    assert occ[1, 0, 1] and occ[3, 1, 0] and occ.sum() == 2  # the miss marks nothing
    m.reset()
    assert not m.occupied.any() and m.n_updates == 0


def test_carving_clears_a_cell_after_enough_rays_pass_through_it():
    cfg = VoxelMapConfig(resolution=0.5, carve=True, hit_weight=2, carve_range=5.0)
    m = VoxelMap((0, 0, 0), (4, 1, 1), cfg)
    m.update((0.25, 0.25, 0.25), [[1.75, 0.25, 0.25]], [True])  # cell 3 hit: count 2
    assert m.occupied[3, 0, 0]
    for expect in (True, False):  # rays now pass it and end at max range beyond
        m.update((0.25, 0.25, 0.25), [[3.9, 0.25, 0.25]], [False])
        assert m.occupied[3, 0, 0] == expect
    assert not m.occupied.any()


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="resolution"):
        VoxelMapConfig(resolution=2.0)
    with pytest.raises(ValueError, match="hi > lo"):
        VoxelMap((0, 0, 0), (0, 1, 1))


def test_straight_and_diagonal_costs_on_an_empty_grid():
    s = GridSearch((10, 1, 1))
    f = s.search(np.ones(10), goal=9)
    assert f.cost_to_go[0] == pytest.approx(9.0)
    assert s.path(f, 0).tolist() == list(range(10))
    s2 = GridSearch((5, 5, 1))
    f2 = s2.search(np.ones(25), goal=int(np.ravel_multi_index((4, 4, 0), (5, 5, 1))))
    assert f2.cost_to_go[0] == pytest.approx(4 * math.sqrt(2))


def test_the_path_goes_through_the_only_gap_in_a_wall():
    shape = (7, 7, 1)
    occ = np.zeros(shape, bool)
    occ[3, 0:6, 0] = True  # a wall at x = 3 with the gap at y = 6
    costs = cell_costs(occ, resolution=1.0, inflation=0.0, proximity_weight=0.0)
    s = GridSearch(shape)
    f = s.search(costs, goal=int(np.ravel_multi_index((6, 0, 0), shape)))
    # (0,0) -> (3,6): 3 diagonal + 3 straight; the same back down to (6,0)
    assert f.cost_to_go[0] == pytest.approx(6 * math.sqrt(2) + 6)
    cells = np.stack(np.unravel_index(s.path(f, 0), shape), axis=1)
    assert [3, 6, 0] in cells.tolist() and not occ[tuple(cells.T)].any()


def test_inflation_makes_cells_near_obstacles_expensive_not_forbidden():
    occ = np.zeros((9, 1, 1), bool)
    occ[4] = True
    c = cell_costs(occ, 0.1, inflation=0.25, inflated_cost=25.0, clearance=0.5)
    assert np.isinf(c[4, 0, 0])
    assert c[3, 0, 0] == c[2, 0, 0] == 25.0  # 0.1 and 0.2 m from the occupied centre
    assert c[1, 0, 0] == pytest.approx(1 + (1 - 0.3 / 0.5))  # proximity term
    assert c[0, 0, 0] == pytest.approx(1 + (1 - 0.4 / 0.5))


def test_a_closed_wall_leaves_the_goal_unreachable():
    shape = (5, 3, 1)
    occ = np.zeros(shape, bool)
    occ[2] = True
    s = GridSearch(shape)
    f = s.search(cell_costs(occ, 1.0, 0.0), goal=int(np.ravel_multi_index((4, 1, 0), shape)))
    assert not f.reachable(0) and s.path(f, 0).size == 0
    assert s.entry_cell(f, np.array([0, 1, 0]), reach=1) is None


def test_an_occupied_cell_can_be_left_but_not_entered():
    shape = (6, 1, 1)
    costs = np.ones(6)
    costs[2] = np.inf  # occupied: cells 0 and 1 are cut off from the goal at 5
    s = GridSearch(shape)
    f = s.search(costs, goal=5)
    assert not f.reachable(0) and not f.reachable(1)
    assert f.cost_to_go[2] == pytest.approx(3.0)  # leaving it is free, entering 3, 4, 5 costs 3
    assert s.entry_cell(f, np.array([2, 0, 0])) == 2  # a drone in an occupied cell gets out
    assert s.entry_cell(f, np.array([0, 0, 0])) == 2  # the nearest cell with a way out
    assert s.entry_cell(f, np.array([0, 0, 0]), reach=1) is None
    assert s.entry_cell(f, np.array([4, 0, 0])) == 4


def test_connectivity_changes_the_diagonal_cost():
    shape = (3, 3, 3)
    goal = int(np.ravel_multi_index((2, 2, 2), shape))
    costs = np.ones(27)
    assert GridSearch(shape, 26).search(costs, goal).cost_to_go[0] == pytest.approx(2 * 3**0.5)
    assert GridSearch(shape, 10).search(costs, goal).cost_to_go[0] == pytest.approx(2 * 2**0.5 + 2)
    assert GridSearch(shape, 6).search(costs, goal).cost_to_go[0] == pytest.approx(6.0)
    with pytest.raises(ValueError, match="connectivity"):
        GridSearch(shape, 8)
