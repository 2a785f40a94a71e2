"""Rooms: a grid of square rooms joined by doors, drawn per seed.

World frame, z up, metres. Room (i, j), i in 0..rooms_x-1, j in 0..rooms_y-1, spans
`[i s, (i+1) s] x [y0 + j s, y0 + (j+1) s]` with s = room_size and y0 = -rooms_y s / 2; walls
(`wall_thickness`, floor to ceiling) run along the room edges and an outer wall closes the
grid, with the flight bounds on its outer faces. Which neighbouring rooms share a door is a
random spanning tree of the room grid (every room reachable) plus `extra_doors` more (loops);
each door is a `door_width` gap at a random place along its wall, at least `door_margin` from
the wall's ends. Start: the centre of room (0, 0); goal: the centre of the far corner room.
Pure data: nothing here imports PyBullet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sh_gym.scenarios._params import _Params
from sh_gym.scenarios.maze import Layout
from sh_gym.scenarios.types import Box

__all__ = ["RoomsParams", "door_edges", "rooms_layout"]


@dataclass(frozen=True)
class RoomsParams(_Params):
    """rooms_x x rooms_y square rooms of `room_size` (m) joined by doors `door_width` (m) wide.

    extra_doors: doors beyond the spanning tree that joins every room (more routes).
    door_margin: least wall (m) between a door and its wall's ends.
    """

    rooms_x: int = 3
    rooms_y: int = 2
    room_size: float = 4.0
    door_width: float = 1.0
    door_margin: float = 0.4
    extra_doors: int = 1
    wall_thickness: float = 0.2
    altitude: float = 1.5
    ceiling: float = 3.0
    time_limit: float = 90.0

    def _check(self) -> None:
        self._positive("door_width", "wall_thickness", "ceiling", "time_limit", "altitude")
        self._require(1 <= self.rooms_x <= 10, "rooms_x", "must be in [1, 10]")
        self._require(1 <= self.rooms_y <= 10, "rooms_y", "must be in [1, 10]")
        self._require(self.rooms_x * self.rooms_y >= 2, "rooms_x", "needs two rooms at least")
        self._require(
            self.room_size - self.wall_thickness > 2.0,
            "room_size",
            "must leave 1 m between a room's centre and its walls",
        )
        self._require(self.door_margin >= 0, "door_margin", "must be >= 0")
        self._require(
            self.door_width + 2 * self.door_margin + self.wall_thickness < self.room_size,
            "door_width",
            "must fit in a wall with door_margin each side",
        )
        self._require(self.extra_doors >= 0, "extra_doors", "must be >= 0")
        self._require(self.altitude < self.ceiling, "altitude", "must be below ceiling")


def door_edges(rng: np.random.Generator, nx: int, ny: int, extra: int) -> set:
    """Doors as pairs of neighbouring rooms ((i, j), (i', j')): a random spanning tree of the
    nx x ny grid (Kruskal on random edge order) plus up to `extra` more edges."""
    edges = [((i, j), (i + 1, j)) for i in range(nx - 1) for j in range(ny)]
    edges += [((i, j), (i, j + 1)) for i in range(nx) for j in range(ny - 1)]
    order = rng.permutation(len(edges))
    parent = {(i, j): (i, j) for i in range(nx) for j in range(ny)}

    def root(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    doors, rest = set(), []
    for k in order:
        a, b = edges[int(k)]
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[ra] = rb
            doors.add((a, b))
        else:
            rest.append((a, b))
    for a, b in rest[:extra]:
        doors.add((a, b))
    return doors


def _segment(lo: float, hi: float, across: float, along_x: bool, t: float, h: float) -> Box:
    """A wall box from lo to hi along its line (m), the line at `across` (m)."""
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    if along_x:
        return Box((mid, across, h / 2), (half, t / 2, h / 2))
    return Box((across, mid, h / 2), (t / 2, half, h / 2))


def rooms_layout(rng: np.random.Generator, p: RoomsParams) -> Layout:
    """The rooms scene for `p`, drawn from `rng` (see the module docstring)."""
    nx, ny, s, t, h = p.rooms_x, p.rooms_y, p.room_size, p.wall_thickness, p.ceiling
    y0 = -ny * s / 2
    doors = door_edges(rng, nx, ny, p.extra_doors)
    walls = [  # the outer wall, corners overlapping
        _segment(-t / 2, nx * s + t / 2, y0, True, t, h),
        _segment(-t / 2, nx * s + t / 2, y0 + ny * s, True, t, h),
        _segment(y0 - t / 2, y0 + ny * s + t / 2, 0.0, False, t, h),
        _segment(y0 - t / 2, y0 + ny * s + t / 2, nx * s, False, t, h),
    ]
    door_at = []
    # every inner wall piece: between rooms a and b, along the shared edge
    for a, b in sorted(
        [((i, j), (i + 1, j)) for i in range(nx - 1) for j in range(ny)]
        + [((i, j), (i, j + 1)) for i in range(nx) for j in range(ny - 1)]
    ):
        vertical = a[0] != b[0]  # wall along y at x = (i+1) s
        if vertical:
            across, lo, hi = b[0] * s, y0 + a[1] * s, y0 + (a[1] + 1) * s
        else:
            across, lo, hi = y0 + b[1] * s, a[0] * s, (a[0] + 1) * s
        lo, hi = lo - t / 2, hi + t / 2
        if (a, b) not in doors:
            walls.append(_segment(lo, hi, across, not vertical, t, h))
            continue
        w, m = p.door_width, p.door_margin + t / 2
        d0 = float(rng.uniform(lo + t / 2 + m, hi - t / 2 - m - w))
        walls.append(_segment(lo, d0, across, not vertical, t, h))
        walls.append(_segment(d0 + w, hi, across, not vertical, t, h))
        door_at.append((a, b, d0 + w / 2))
    start = (0.5 * s, y0 + 0.5 * s, p.altitude)
    goal = ((nx - 0.5) * s, y0 + (ny - 0.5) * s, p.altitude)
    return Layout(
        start,
        goal,
        walls,
        (-t / 2, y0 - t / 2, 0.0),
        (nx * s + t / 2, -y0 + t / 2, h),
        {"doors": [[list(a), list(b), c] for a, b, c in door_at]},
    )
