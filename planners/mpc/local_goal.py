"""The lidar "local goal" heuristic, shared so every MPC planner can steer the same way.

When the goal is farther than the free space measured towards it, the MPC's cost would pull
the drone straight at whatever is in the way (a wall, a box in line with the goal) and the
plan stalls in front of it. The heuristic keeps the goal's distance but turns it towards
the measured ray whose eroded free point comes nearest the goal:

    rel = goal - p,  d = |rel|
    if d <= f(goal direction) - margin: keep the goal (it is in measured free space)
    else: j = argmin_i |scale * f_i * u_i - rel|,  local goal = p + d * u_j

with u_i the world-aligned ray directions and f_i their free distances (m) for the agent
centre. It reproduces SH-MPC's rule (`planners/sh_mpc.py`, written independently), where
f(goal direction) is the SH region's radius; without a region it is the free distance of
the ray nearest the goal direction. A departure from the papers' plain goal cost, so a
comparison should give every planner the same rule: only the constraint then differs.

`ScanFreeDistances` computes f_i the way SH-MPC's fit does (geometric erosion by the agent
radius plus a clearance, then the angular-resolution margin; `planners.sh.preprocess`),
from the lidar's fixed body-frame pattern, so its KD-tree and spacing are built once.
Frames: world frame for positions and the returned goal; metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.config import knob
from planners.mpc import step_kernels
from planners.sh.preprocess import DirectionIndex, angular_margin, erode_geometric
from planners.sh.sampling import angular_spacing
from sh_gym.contract import ray_known

__all__ = ["LocalGoalConfig", "ScanFreeDistances", "local_goal"]


@dataclass(frozen=True)
class LocalGoalConfig:
    """Settings of the local-goal rule (SH-MPC's defaults), a planner config section.

    enabled: steer the cost towards the local goal (else the env's goal). scale: the
    candidate point along ray i is scale * f_i (in (0, 1]; < 1 prefers rays with room
    beyond the point). margin_scale: angular-resolution margin (see
    `planners.sh.preprocess.angular_margin`; SH-MPC's fit uses 2). radius (m): radius of
    concern R (ranges pulled in to R); None: v_max * horizon + r, decided by the planner.
    The goal's margin (m, the goal counts as inside the measured free space only if this
    much short of it) and the erosion clearance beyond the agent radius (m) are the
    planner's `margins.constraint` and `margins.safety` (one knob each, shared with the
    constraint).
    """

    enabled: bool = knob(True, "-", "steer the cost towards the lidar local goal")
    scale: float = knob(0.8, "", "fraction in (0, 1] of each ray's free distance it may use")
    margin_scale: float = knob(2.0, "", "angular-resolution margin of the free distances")
    radius: float | None = knob(
        None, "m", "radius of concern of the free distances (None: v_max * horizon + r)"
    )

    def __post_init__(self) -> None:
        if not (0.0 < self.scale <= 1.0):
            raise ValueError(f"scale must be in (0, 1], got {self.scale!r}")
        for name in ("margin_scale",):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")
        if self.radius is not None and not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"radius must be > 0 m, got {self.radius!r}")


def local_goal(
    position: np.ndarray,
    goal: np.ndarray,
    directions: np.ndarray,
    free: np.ndarray,
    scale: float = 0.8,
    margin: float = 0.05,
    goal_free: float | None = None,
) -> np.ndarray:
    """The goal the MPC should pull towards this step (world frame, m); pure.

    Args:
        position: (3,) drone position (world, m). goal: (3,) goal (world, m).
        directions: (n, 3) unit ray directions, world-aligned axes.
        free: (n,) free distance (m) of the agent centre along each ray (>= 0).
        scale, margin: see `LocalGoalConfig`.
        goal_free: free distance (m) towards the goal if the caller has a better one
            (SH-MPC: its region's radius); None: that of the ray nearest the goal direction.

    Returns the goal itself when it is within the measured free space (or no ray is
    given, or the drone is on the goal), else a point at the goal's distance along the
    best ray (see the module docstring).
    """
    p0 = np.asarray(position, dtype=float).reshape(3)
    g = np.asarray(goal, dtype=float).reshape(3)
    u = np.asarray(directions, dtype=float).reshape(-1, 3)
    f = np.asarray(free, dtype=float).reshape(-1)
    if f.shape[0] != u.shape[0]:
        raise ValueError(f"need one free distance per direction, got {f.shape} for {u.shape}")
    rel = g - p0
    dist = float(np.linalg.norm(rel))
    if dist < 1e-9 or u.shape[0] == 0:
        return g.copy()
    if goal_free is None:
        goal_free = float(f[int(np.argmax(u @ (rel / dist)))])
    if dist <= goal_free - margin:
        return g.copy()
    if step_kernels.available():  # the same search as below, compiled
        best = step_kernels.nearest_candidate_kernel(u, f, scale, rel)
    else:
        cand = (scale * f)[:, None] * u
        best = int(np.argmin(np.sum((cand - rel) ** 2, axis=1)))
    return p0 + dist * u[best]


class ScanFreeDistances:
    """Eroded free distances (m) along a lidar's fixed body-frame ray pattern.

    agent_radius: erosion radius r + clearance (m). radius: radius of concern R (m);
    ranges are pulled in to R and free distances capped at R - agent_radius.
    margin_scale: angular-resolution margin (0 = off). Same computation as
    `planners.sh.SHFreeSpace.free_distances` (without its sphere-point bounds).
    """

    def __init__(
        self, directions: np.ndarray, agent_radius: float, radius: float, margin_scale: float = 2.0
    ) -> None:
        if not (radius > agent_radius >= 0):
            raise ValueError(f"need radius > agent_radius >= 0, got {radius}, {agent_radius}")
        u = np.asarray(directions, dtype=float).reshape(-1, 3)
        self.directions = u / np.linalg.norm(u, axis=1, keepdims=True)
        self.index = DirectionIndex(self.directions)
        self.spacing = angular_spacing(self.directions, k=4)
        self.agent_radius, self.radius = float(agent_radius), float(radius)
        self.margin_scale = float(margin_scale)

    @property
    def cap(self) -> float:
        return self.radius - self.agent_radius

    def __call__(self, ranges: np.ndarray, rotation: np.ndarray | None = None):
        """(world-aligned directions (n, 3), free distances (n,) >= 0) for one scan.

        ranges: (n,) m along the body-frame pattern (no-hit rays at max range). A NaN,
        inf or negative range is unknown (`sh_gym.contract.ray_known`): it adds no
        obstacle point and its own free distance is 0 (nothing proves it free).
        rotation: (3, 3) body -> world (None: identity). Erosion is rotation invariant,
        so it runs in the body frame.
        """
        rg = np.asarray(ranges, dtype=float).reshape(-1)
        if rg.shape[0] != self.directions.shape[0]:
            raise ValueError(f"need {self.directions.shape[0]} ranges, got {rg.shape[0]}")
        known = ray_known(rg)
        rg = np.where(known, np.minimum(rg, self.radius), self.radius)
        free = erode_geometric(self.index, self.directions, rg, self.agent_radius, self.cap)
        if self.margin_scale > 0:
            free = angular_margin(free, self.spacing, self.margin_scale)
        free = np.where(known, free, 0.0)
        u = self.directions if rotation is None else self.directions @ np.asarray(rotation).T
        return u, np.maximum(free, 0.0)
