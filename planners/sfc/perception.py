"""The SFC perception part: the step's local goal, seed segment and polytope, once per step.

`SFCPart` ("sfc") reads the scan's eroded free distances (the "scan_free" part,
`planners.perception.ellipsoids.ScanFreePart`) and the percept's hits, and returns an
`SFCPercept`: the lidar local goal (`planners.mpc.local_goal`, the rule every MPC planner
shares), the seed segment from the drone towards it (as long as the free distance along it
allows), and the `SafePolytope` among the hits (`planners.sfc.polytope`). World frame, m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.mpc.constraints import StepContext, box_exit_distance
from planners.mpc.local_goal import local_goal
from planners.sfc.polytope import SafePolytope, safe_polytope

__all__ = ["SFCPart", "SFCPercept"]


@dataclass(frozen=True)
class SFCPercept:
    """One step's SFC perception: polytope (`SafePolytope`), seed (2, 3) segment from the
    drone, local_goal (3,) the point the cost pulls towards (world, m)."""

    polytope: SafePolytope
    seed: np.ndarray
    local_goal: np.ndarray


class SFCPart:
    """Perception part "sfc" (no per-episode state).

    inflation (m): agent radius + margins.safety, the faces' move-in. radius (m): radius of
    concern (clip). keep_inside (m): margins.constraint (faces nearer the drone are
    repaired). max_faces, min_seed_length (m): `SFCConfig`. goal_scale / goal_margin (m):
    the local-goal rule's scale and margin; use_local_goal False: seed towards the goal.
    scan_part: name of the free-distance part it reads. bounds: a `BoundsConstraint` (or
    None): the local goal's free distances (seed and cost) are also capped at the flight
    bounds the MPC keeps to (`SFCConfig.goal_in_bounds`). braking_time (s): every face the
    repair moves or adds leaves the drone ``keep_inside + braking_time * max(0, n . v)``
    inside, v the measured velocity (world, m/s; `SFCConfig.braking_time`).
    spacing (rad) and margin_scale: the polytope's sampling margin (`safe_polytope`, step 5;
    `SFCConfig.margin_scale`; 0: off).
    """

    def __init__(
        self,
        inflation: float,
        radius: float,
        keep_inside: float,
        max_faces: int,
        min_seed_length: float,
        goal_scale: float,
        goal_margin: float,
        use_local_goal: bool = True,
        scan_part: str = "scan_free",
        bounds=None,
        name: str = "sfc",
        braking_time: float = 0.0,
        spacing: float = 0.0,
        margin_scale: float = 0.0,
    ) -> None:
        self.spacing, self.margin_scale = float(spacing), float(margin_scale)
        if not (np.isfinite(braking_time) and braking_time >= 0):
            raise ValueError(f"braking_time must be >= 0 s, got {braking_time!r}")
        self.braking_time = float(braking_time)
        self.bounds = bounds
        self.name, self.scan_part = name, scan_part
        self.inflation, self.radius, self.keep_inside = inflation, radius, keep_inside
        self.max_faces, self.min_seed_length = int(max_faces), float(min_seed_length)
        self.goal_scale, self.goal_margin = goal_scale, goal_margin
        self.use_local_goal = bool(use_local_goal)

    def reset(self) -> None:
        """No per-episode state."""

    def __call__(self, percept: StepContext) -> SFCPercept:
        p0 = np.asarray(percept.x0[:3], dtype=float)
        scan = percept.parts.get(self.scan_part)
        if scan is not None:
            dirs, free = scan
        else:  # a percept without the raw scan (tests): directions of the cloud, no room
            pts = np.nan_to_num(np.asarray(percept.points, dtype=float))
            rg = np.linalg.norm(pts, axis=1)
            dirs, free = pts / np.maximum(rg, 1e-12)[:, None], np.zeros(rg.shape[0])
        goal = np.asarray(percept.goal, dtype=float)
        if self.bounds is not None and dirs.shape[0]:
            lo, hi = self.bounds.box(percept.interface)
            free = np.minimum(free, box_exit_distance(p0, dirs, lo, hi))
        if self.use_local_goal and dirs.shape[0]:
            goal = local_goal(p0, goal, dirs, free, self.goal_scale, self.goal_margin)
        rel = goal - p0
        dist = float(np.linalg.norm(rel))
        u = rel / dist if dist > 1e-9 else np.array([1.0, 0.0, 0.0])
        f_u = float(free[int(np.argmax(dirs @ u))]) if dirs.shape[0] else 0.0
        seed = np.stack([p0, p0 + max(min(dist, f_u), self.min_seed_length) * u])
        hits = np.asarray(percept.points, dtype=float)[np.asarray(percept.hits, dtype=bool)]
        poly = safe_polytope(
            hits + p0,
            p0,
            seed[1],
            self.inflation,
            self.radius,
            keep_inside=self.keep_inside,
            max_faces=self.max_faces,
            velocity=np.asarray(percept.x0[3:6], dtype=float),
            braking_time=self.braking_time,
            spacing=self.spacing,
            margin_scale=self.margin_scale,
        )
        return SFCPercept(poly, seed, goal)
