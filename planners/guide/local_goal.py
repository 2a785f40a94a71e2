"""The guided local-goal rule: the farthest guide-path point inside the current free region.

    q = the last point of the guide path (drone -> goal, world frame) with
        |q - p| <= r(u) - margin,  u = (q - p) / |q - p|
    local goal = goal                 if q is the goal
               = p + L * u            otherwise, L = max(|q - p|, |goal - p|)

r(u) is the free region's radius (m) in direction u around the measurement position p: SH-MPC's
star-convex region, or, for planners without one, the eroded free distance of the lidar ray
nearest u (`ray_radius`). Since the region is star-shaped about p, q is reachable in a straight
line inside it; keeping the goal's distance (like `planners.mpc.local_goal`) keeps the cost's
pull as strong as without the guide. When the last path point inside the region is closer than
`min_reach` (the path leaves the region right in front of the drone, through an opening the
order-L region smooths over, say), the direction to a point a few centimetres away is noise;
the direction is then that of `carrot(path, carrot_distance)`, the path point that far along the
path (outside the region: the MPC's constraint still keeps the plan inside). Returns None when no
path point is inside the region at all (the caller then falls back to
`planners.mpc.local_goal`). `guide_goal` is the MPC planners' entry: the rule with a guide
step's path and a `GuideConfig`, noted in the step record.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

__all__ = ["GuidedGoal", "carrot", "guide_goal", "guided_local_goal", "ray_radius"]


class GuidedGoal(NamedTuple):
    """goal: the local goal (3,) world m; point: the chosen path point q (3,) world m;
    index: q's index in the path."""

    goal: np.ndarray
    point: np.ndarray
    index: int


def guided_local_goal(
    position: np.ndarray,
    goal: np.ndarray,
    path: np.ndarray,
    radius: Callable[[np.ndarray], np.ndarray],
    margin: float = 0.05,
    min_reach: float = 0.5,
    carrot_distance: float = 1.0,
) -> GuidedGoal | None:
    """The local goal from the guide path (`GuidedGoal`), or None (see the module docstring).

    position, goal: (3,) world (m). path: (m, 3) world points (m) from near the drone to the
    goal, in order. radius: maps unit directions (k, 3) (world-aligned) to the region's
    radius (k,) in m. margin (m): a point counts as inside only this far within the boundary.
    min_reach (m), carrot_distance (m): below min_reach, aim at the path point
    carrot_distance along the path instead (see the module docstring; index -1 then).
    """
    p0 = np.asarray(position, dtype=float).reshape(3)
    g = np.asarray(goal, dtype=float).reshape(3)
    pts = np.asarray(path, dtype=float).reshape(-1, 3)
    if pts.shape[0] == 0:
        return None
    rel = pts - p0
    dist = np.linalg.norm(rel, axis=1)
    far = dist > 1e-6
    inside = np.zeros(dist.shape, dtype=bool)
    if far.any():
        r = np.asarray(radius(rel[far] / dist[far, None]), dtype=float).reshape(-1)
        inside[far] = dist[far] <= r - margin
    cand = np.flatnonzero(inside)
    if cand.size == 0:
        return None
    last = int(cand[-1])
    q = pts[last]
    if np.linalg.norm(q - g) < 1e-9:
        return GuidedGoal(g.copy(), q.copy(), last)
    if dist[last] < min_reach:
        aim = carrot(pts, carrot_distance)
        d_aim = float(np.linalg.norm(aim - p0))
        if d_aim < 1e-6:
            return None
        u = (aim - p0) / d_aim
        length = max(d_aim, float(np.linalg.norm(g - p0)))
        return GuidedGoal(p0 + length * u, aim, -1)
    u = rel[last] / dist[last]
    length = max(float(dist[last]), float(np.linalg.norm(g - p0)))
    return GuidedGoal(p0 + length * u, q.copy(), last)


def guide_goal(
    step,
    position: np.ndarray,
    goal: np.ndarray,
    radius: Callable[[np.ndarray], np.ndarray],
    margin: float,
    config,
    record=None,
) -> np.ndarray | None:
    """`guided_local_goal` on a guide step's path (`GuideStep.path`, world m) with the knobs of
    `config` (`GuideConfig.min_reach`, `.carrot`); the local goal (3,) world m, or None for the
    caller's lidar rule. With a step `record`, notes `local_goal_source` ("guide" / "lidar")
    and the chosen `guide_point` (world m) in its info."""
    lg = guided_local_goal(
        position, goal, step.path, radius, margin, config.min_reach, config.carrot
    )
    if record is not None:
        record.info["local_goal_source"] = "lidar" if lg is None else "guide"
        if lg is not None:
            record.info["guide_point"] = lg.point.tolist()
    return None if lg is None else lg.goal


def carrot(path: np.ndarray, distance: float) -> np.ndarray | None:
    """The point (3,) world m of `path` (m, 3) at `distance` (m) along it (its last point if
    it is shorter; linear between points); None for an empty path."""
    pts = np.asarray(path, dtype=float).reshape(-1, 3)
    if pts.shape[0] == 0:
        return None
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if distance >= s[-1]:
        return pts[-1].copy()
    k = int(np.searchsorted(s, distance, side="right")) - 1
    t = (distance - s[k]) / seg[k] if seg[k] > 0 else 0.0
    return pts[k] + t * (pts[k + 1] - pts[k])


def ray_radius(directions: np.ndarray, free: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """A region radius from per-ray free distances: r(u) = free distance (m) of the ray whose
    direction (world-aligned unit vectors (n, 3)) is nearest u."""
    dirs = np.asarray(directions, dtype=float).reshape(-1, 3)
    f = np.asarray(free, dtype=float).reshape(-1)
    if f.shape[0] != dirs.shape[0]:
        raise ValueError(f"need one free distance per direction, got {f.shape} for {dirs.shape}")

    def radius(u: np.ndarray) -> np.ndarray:
        return f[np.argmax(np.asarray(u, dtype=float).reshape(-1, 3) @ dirs.T, axis=1)]

    return radius
