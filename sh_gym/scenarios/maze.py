"""Maze: floor-to-ceiling walls on a square grid of cells with exactly one route between any two
cells (a perfect maze, drawn per seed by a randomised depth-first search).

World frame, z up, metres. Cell (i, j), i, j in 0..size-1, has its centre at
`((i + 0.5) cell, (j + 0.5 - size / 2) cell)`; walls run along the cell edges, `wall_thickness`
thick, and the outer wall closes the maze, with the flight bounds on its outer faces (no way
round). Start: the centre of cell (0, 0); goal: the centre of cell (size-1, size-1). Collinear
neighbouring wall pieces are merged into one box, so a maze of n cells has far fewer than the
2n edges' worth of obstacles. Pure data: nothing here imports PyBullet.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sh_gym.scenarios._params import _Params
from sh_gym.scenarios.types import Box, Obstacle

__all__ = ["Layout", "MazeParams", "maze_layout", "perfect_maze", "wall_boxes"]


class Layout(NamedTuple):
    """A generated scene before the generic checks: start and goal (m), obstacles, bounds
    (m), and metadata for the spec."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    obstacles: list[Obstacle]
    bounds_min: tuple[float, float, float]
    bounds_max: tuple[float, float, float]
    meta: dict


@dataclass(frozen=True)
class MazeParams(_Params):
    """A perfect maze of `size` x `size` cells (one route between any two cells).

    size: cells per side (>= 2). cell: cell pitch, wall centre to wall centre (m).
    wall_thickness (m); walls reach `ceiling` (m). The drone starts in one corner cell and
    its goal is the centre of the opposite one, both at `altitude` (m).
    """

    size: int = 4
    cell: float = 2.5
    wall_thickness: float = 0.2
    altitude: float = 1.5
    ceiling: float = 3.0
    time_limit: float = 90.0

    def _check(self) -> None:
        self._positive("wall_thickness", "ceiling", "time_limit", "altitude")
        self._require(2 <= self.size <= 20, "size", "must be in [2, 20]")
        self._require(
            self.cell - self.wall_thickness > 2.0,
            "cell",
            "must leave 1 m between a cell's centre and its walls (cell - wall_thickness > 2)",
        )
        self._require(self.altitude < self.ceiling, "altitude", "must be below ceiling")


def perfect_maze(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Open passages of a perfect n x n maze (randomised depth-first search from cell (0, 0)).

    Returns (open_x, open_y): open_x[i, j] is True when cells (i, j) and (i+1, j) are joined
    ((n-1, n) bool); open_y[i, j] when (i, j) and (i, j+1) are ((n, n-1) bool). Exactly
    n*n - 1 passages are open, and they join every cell: a spanning tree.
    """
    open_x = np.zeros((n - 1, n), dtype=bool)
    open_y = np.zeros((n, n - 1), dtype=bool)
    seen = np.zeros((n, n), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:
        i, j = stack[-1]
        nbrs = [
            (a, b)
            for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1))
            if 0 <= a < n and 0 <= b < n and not seen[a, b]
        ]
        if not nbrs:
            stack.pop()
            continue
        a, b = nbrs[int(rng.integers(len(nbrs)))]
        if a != i:
            open_x[min(a, i), j] = True
        else:
            open_y[i, min(b, j)] = True
        seen[a, b] = True
        stack.append((a, b))
    return open_x, open_y


def wall_boxes(closed: np.ndarray, along_x: bool, cell: float, t: float, h: float, y0: float):
    """Boxes for the closed edges of one family of grid lines, collinear runs merged.

    closed[k, m]: the edge on line k (at coordinate k * cell across the walls) between grid
    positions m and m+1 along it is a wall. along_x: the walls run along x (lines of constant
    y, y = y0 + k * cell); else along y (x = k * cell). Each box overlaps t/2 past both ends
    so corners close. Returns a list of `Box`.
    """
    out = []
    for k in range(closed.shape[0]):
        m = 0
        row = closed[k]
        while m < row.size:
            if not row[m]:
                m += 1
                continue
            m1 = m
            while m1 + 1 < row.size and row[m1 + 1]:
                m1 += 1
            lo, hi = m * cell - t / 2, (m1 + 1) * cell + t / 2
            across = k * cell
            if along_x:
                c = ((lo + hi) / 2, y0 + across, h / 2)
                half = ((hi - lo) / 2, t / 2, h / 2)
            else:
                c = (across, y0 + (lo + hi) / 2, h / 2)
                half = (t / 2, (hi - lo) / 2, h / 2)
            out.append(Box(c, half))
            m = m1 + 1
    return out


def maze_layout(rng: np.random.Generator, p: MazeParams) -> Layout:
    """The maze scene for `p`, drawn from `rng` (see the module docstring)."""
    n, c, t, h = p.size, p.cell, p.wall_thickness, p.ceiling
    open_x, open_y = perfect_maze(rng, n)
    y0 = -n * c / 2
    # lines x = k c (k = 0..n) carry walls between cells (k-1, j) and (k, j); the outer lines
    # are closed everywhere. Likewise lines y = y0 + k c.
    closed_vx = np.ones((n + 1, n), dtype=bool)
    closed_vx[1:n] = ~open_x
    closed_hy = np.ones((n + 1, n), dtype=bool)
    closed_hy[1:n] = ~open_y.T
    walls = wall_boxes(closed_vx, False, c, t, h, y0) + wall_boxes(closed_hy, True, c, t, h, y0)
    start = (0.5 * c, y0 + 0.5 * c, p.altitude)
    goal = ((n - 0.5) * c, y0 + (n - 0.5) * c, p.altitude)
    return Layout(
        start,
        goal,
        walls,
        (-t / 2, y0 - t / 2, 0.0),
        (n * c + t / 2, -y0 + t / 2, h),
        {"route_cells": route_length(open_x, open_y, (0, 0), (n - 1, n - 1))},
    )


def route_length(open_x: np.ndarray, open_y: np.ndarray, a, b) -> int:
    """Number of cells on the route from cell a to cell b (inclusive), breadth-first."""
    n = open_y.shape[0]
    dist = {tuple(a): 1}
    frontier = [tuple(a)]
    while frontier:
        nxt = []
        for i, j in frontier:
            steps = []
            if i + 1 < n and open_x[i, j]:
                steps.append((i + 1, j))
            if i > 0 and open_x[i - 1, j]:
                steps.append((i - 1, j))
            if j + 1 < n and open_y[i, j]:
                steps.append((i, j + 1))
            if j > 0 and open_y[i, j - 1]:
                steps.append((i, j - 1))
            for s in steps:
                if s not in dist:
                    dist[s] = dist[(i, j)] + 1
                    nxt.append(s)
        frontier = nxt
    return int(dist.get(tuple(b), 0))
