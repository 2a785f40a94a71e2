"""The Maze and Rooms generators: one route per maze, doors where the layout says, seeded."""

import numpy as np
import pytest

from sh_gym.scenarios import MazeParams, RoomsParams, ScenarioError, make_scenario
from sh_gym.scenarios.geometry import min_signed_distance
from sh_gym.scenarios.maze import perfect_maze, route_length
from sh_gym.scenarios.rooms import door_edges


@pytest.mark.parametrize("n", [2, 4, 7])
def test_perfect_maze_is_a_spanning_tree(n):
    ox, oy = perfect_maze(np.random.default_rng(n), n)
    assert ox.sum() + oy.sum() == n * n - 1  # a tree: exactly one route between two cells
    assert all(route_length(ox, oy, (0, 0), (i, j)) > 0 for i in range(n) for j in range(n))


def test_maze_walls_match_the_passages_and_the_seed_changes_them():
    layouts = set()
    for seed in range(4):
        spec = make_scenario("Maze", np.random.default_rng(seed))
        p = MazeParams()
        ox, oy = perfect_maze(np.random.default_rng(seed), p.size)
        y0 = -p.size * p.cell / 2
        # the midpoint of each inner cell edge at flight height: free if open, in a wall if not
        mids, want = [], []
        for i in range(p.size - 1):
            for j in range(p.size):
                mids.append(((i + 1) * p.cell, y0 + (j + 0.5) * p.cell, p.altitude))
                want.append(ox[i, j])
        for i in range(p.size):
            for j in range(p.size - 1):
                mids.append(((i + 0.5) * p.cell, y0 + (j + 1) * p.cell, p.altitude))
                want.append(oy[i, j])
        sd = min_signed_distance(spec.obstacles, np.array(mids))
        want = np.array(want)
        assert np.all(sd[want] >= (p.cell - p.wall_thickness) / 2 - 1e-9)
        assert np.all(sd[~want] < 0)
        assert spec.metadata["route_cells"] == route_length(ox, oy, (0, 0), (3, 3))
        layouts.add(tuple(ox.ravel()) + tuple(oy.ravel()))
    assert len(layouts) > 1


def test_rooms_doors_are_open_and_every_room_is_reachable():
    p = RoomsParams(rooms_x=3, rooms_y=3, extra_doors=2)
    for seed in range(3):
        spec = make_scenario(
            "Rooms", np.random.default_rng(seed), rooms_x=3, rooms_y=3, extra_doors=2
        )
        doors = spec.metadata["doors"]
        assert len(doors) == 9 - 1 + 2
        y0 = -3 * p.room_size / 2
        for a, b, c in doors:
            if a[0] != b[0]:  # a wall along y at x = b_x s: the door centre is at y = c
                point = (b[0] * p.room_size, c, p.altitude)
            else:
                point = (c, y0 + b[1] * p.room_size, p.altitude)
            assert min_signed_distance(spec.obstacles, np.array([point]))[0] == pytest.approx(
                p.door_width / 2
            )
    edges = door_edges(np.random.default_rng(0), 4, 3, 0)
    parent = {(i, j): (i, j) for i in range(4) for j in range(3)}

    def root(x):
        while parent[x] != x:
            x = parent[x]
        return x

    for a, b in edges:
        parent[root(a)] = root(b)
    assert len(edges) == 11 and len({root(r) for r in parent}) == 1


def test_bad_maze_and_rooms_parameters_name_the_field():
    with pytest.raises(ScenarioError, match="size"):
        MazeParams(size=1)
    with pytest.raises(ScenarioError, match="cell"):
        MazeParams(cell=2.0)
    with pytest.raises(ScenarioError, match="door_width"):
        RoomsParams(door_width=3.5)
    with pytest.raises(ScenarioError, match="valid"):
        make_scenario("Maze", np.random.default_rng(0), width=3)
