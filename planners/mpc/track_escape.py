"""Escape directions scored by the moving tracks' predictions.

A drone that flies at `speed` (m/s) along unit direction u from p0 is at p0 + speed u t.
`predicted_scores` gives, per direction, the smallest normalised clearance
(`planners.mpc.track_constraint.track_clearance`, >= 0 means clear) from every given
moving track's predicted shape over the escape window `times` (s): the escape prefers
directions that are still clear when the tracks have moved on. World frame, m, s.
"""

from __future__ import annotations

import numpy as np

ESCAPE_TIMES = np.linspace(0.3, 1.5, 5)  # s, the window an escape direction is scored over


def predicted_scores(
    constraint, tracks, p0: np.ndarray, directions: np.ndarray, speed: float, times=ESCAPE_TIMES
) -> np.ndarray:
    """(n,) the worst clearance along each unit direction (n, 3); +inf with no tracks."""
    u = np.asarray(directions, dtype=float)
    t = np.asarray(times, dtype=float)
    if not tracks or u.shape[0] == 0:
        return np.full(u.shape[0], np.inf)
    pos = np.asarray(p0, dtype=float)[None, None, :] + speed * t[None, :, None] * u[:, None, :]
    flat = pos.reshape(-1, 3)
    tt = np.tile(t, u.shape[0])
    g = constraint.clearance(tracks, flat, tt)  # (k, n * len(t))
    return g.min(axis=0).reshape(u.shape[0], t.shape[0]).min(axis=1)


def qualified(scores: np.ndarray) -> np.ndarray:
    """Directions clear of every prediction; if there is none, the least bad (bool (n,))."""
    best = float(np.max(scores)) if scores.size else 0.0
    return scores >= min(0.0, best) - 1e-9


def ranked_directions(
    scores: np.ndarray, free: np.ndarray, room: np.ndarray | None, min_free: float
) -> np.ndarray:
    """Indices of the directions with free distance and room (m) of at least `min_free`,
    best score first (ties: more free distance, then the lower index)."""
    free = np.asarray(free, dtype=float)
    ok = free >= min_free
    if room is not None:
        ok &= np.asarray(room, dtype=float) >= min_free
    key = np.where(ok, np.minimum(scores, 1.0) + 1e-3 * np.minimum(free, 5.0), -np.inf)
    return np.argsort(-key, kind="stable")[: int(ok.sum())]


def best_direction(
    scores: np.ndarray,
    directions: np.ndarray,
    free: np.ndarray,
    room: np.ndarray | None,
    min_free: float,
) -> np.ndarray | None:
    """The direction with the best score among those with free distance and room (m) of
    at least `min_free` (ties: more free distance); None if there is none."""
    order = ranked_directions(scores, free, room, min_free)
    return np.asarray(directions, dtype=float)[order[0]].copy() if order.size else None


def static_safe_direction(
    scores: np.ndarray,
    directions: np.ndarray,
    free: np.ndarray,
    room: np.ndarray | None,
    min_free: float,
    x0: np.ndarray,
    speed: float,
    model: tuple[np.ndarray, np.ndarray],
    brake_steps: int = 8,
    candidates: int = 32,
) -> np.ndarray | None:
    """`best_direction`, restricted to directions that keep the drone in the static free space.

    A candidate u (unit, world frame) passes when, from the state x0 = [p, v] (6,) (m, m/s),
    the closed loop `model` = (A (6, 6), B (6, 3)) over one decision period, commanded
    speed * u (m/s) for one period and then 0 (braking) for `brake_steps` periods, keeps
    every predicted position q within the eroded free distance `free` (m) of the scan ray
    nearest to q's bearing from p0: the current velocity is part of the prediction, so a
    drone still sliding towards a wall does not pick a direction it cannot reach without
    touching it. Candidates are tried in `ranked_directions`' order (at most `candidates`);
    None if none passes.
    """
    u = np.asarray(directions, dtype=float)
    free = np.asarray(free, dtype=float)
    order = ranked_directions(scores, free, room, min_free)[:candidates]
    if order.size == 0:
        return None
    a, b = model
    x0 = np.asarray(x0, dtype=float).reshape(6)
    x = (a @ x0)[None, :] + (speed * u[order]) @ b.T  # (m, 6) after the commanded period
    positions = [x[:, 0:3]]
    for _ in range(brake_steps):
        x = x @ a.T
        positions.append(x[:, 0:3])
    q = np.stack(positions, axis=1) - x0[None, None, 0:3]  # (m, K, 3) from p0
    r = np.linalg.norm(q, axis=2)
    bearing = q / np.maximum(r, 1e-9)[..., None]
    nearest = np.argmax(bearing @ u.T, axis=2)  # (m, K) index of the nearest ray
    inside = (r <= free[nearest]) | (r < 1e-6)
    passing = np.flatnonzero(inside.all(axis=1))
    if passing.size == 0:
        return None
    return u[order[passing[0]]].copy()
