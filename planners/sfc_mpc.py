"""SFC-MPC: the MPC of SH-MPC inside a safe-flight-corridor polytope (Liu et al., RA-L 2017).

Each decision step: lidar hits (world frame) -> the lidar local goal (`planners.mpc.local_goal`,
the rule every MPC planner shares, with each ray's free distance also capped at the flight
bounds the MPC keeps to: `goal_in_bounds`) -> a seed segment from the drone towards it, as
long as the free distance along it allows -> DecompUtil's polytope around
the segment (PyPI ``pydecomp``), every face moved in by the agent radius plus
`safety_margin`, clipped to the radius of concern, repaired so that it contains the drone
(`planners.sfc.polytope`) -> the same model, cost, horizon, solvers and fallbacks as SH-MPC
with ``A p <= b - constraint_margin`` at every knot and intermediate sample
(`planners.sfc.constraint`).

Margins as SH-MPC's: `safety_margin` (5 cm) is SH-MPC's erosion margin beyond the agent radius
(here: how far beyond the agent radius each face moves in), `constraint_margin` (5 cm) its plan
margin inside the region's boundary (here: inside each face).

    planner = planners.make("sfc-mpc", env)        # needs pip install 'sh-gym[sfc]'
    action, _ = planner.predict(obs)
    planner.last_polytope.A, planner.last_record.info["polytope_faces"]

If a lidar hit is within the inflation radius of the drone there is no polytope: the MPC is
skipped and the drone backs away as SH-MPC's does (`SHFreeSpace.escape_direction`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.mpc.constraints import BoundsConstraint, StepContext, box_exit_distance
from planners.mpc.local_goal import LocalGoalConfig, ScanFreeDistances, local_goal
from planners.mpc.planner import MPCPlannerConfig, RecedingHorizonPlanner
from planners.sfc.constraint import PolytopeConstraint
from planners.sfc.polytope import DecompStatus, SafePolytope, safe_polytope


@dataclass(frozen=True)
class SFCMPCConfig(MPCPlannerConfig):
    """SFC-MPC settings: the common MPC fields (`MPCPlannerConfig`) plus

    region_radius: radius of concern (m); None: v_max * horizon + agent radius (SH-MPC's).
    safety_margin (m): faces move in by agent radius + safety_margin (SH-MPC's erosion margin).
    constraint_margin (m): plans keep this far inside every face (SH-MPC's plan margin).
    max_faces: polytope faces the MPC can hold (more: the nearest are kept, status truncated).
    min_seed_length (m): shortest seed segment, where the free distance towards the local
    goal is smaller. goal_in_bounds: the local goal's free distances stop at the flight
    bounds (shrunk by the agent radius and bounds_margin), which the lidar does not see; a
    departure from the shared rule (`planners.mpc.local_goal`), which SH-MPC and the
    ellipsoid baselines use unchanged. Without it, seed 1 of NarrowGap with 1.2 m boxes
    (start in line with a box whose outer face touches the bounds) was stuck at every gap
    width: the goal pointed round the outside of the box, through the bounds, so the
    polytope (or the cost) left out the gap. escape, escape_speed (m/s): as SH-MPC's, when
    a hit is within the inflation radius. local_goal_margin (m), local_goal_clearance (m),
    local_goal_margin_scale, local_goal_radius (m): `LocalGoalConfig`'s fields, at SH-MPC's
    values (as the ellipsoid baselines have them).
    """

    region_radius: float | None = None
    safety_margin: float = 0.05
    constraint_margin: float = 0.05
    max_faces: int = 32
    min_seed_length: float = 0.1
    goal_in_bounds: bool = True
    escape: bool = True
    escape_speed: float = 0.3
    local_goal_margin: float = LocalGoalConfig.margin
    local_goal_clearance: float = LocalGoalConfig.clearance
    local_goal_margin_scale: float = LocalGoalConfig.margin_scale
    local_goal_radius: float | None = LocalGoalConfig.radius

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.region_radius is not None and not self.region_radius > 0:
            raise ValueError(f"region_radius must be > 0 m, got {self.region_radius!r}")
        for name in ("safety_margin", "constraint_margin"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0 m, got {v!r}")
        if int(self.max_faces) != self.max_faces or self.max_faces < 14:
            raise ValueError(f"max_faces must be an integer >= 14, got {self.max_faces!r}")
        if not (np.isfinite(self.min_seed_length) and self.min_seed_length > 0):
            raise ValueError(f"min_seed_length must be > 0 m, got {self.min_seed_length!r}")
        if not (np.isfinite(self.escape_speed) and self.escape_speed > 0):
            raise ValueError(f"escape_speed must be > 0 m/s, got {self.escape_speed!r}")
        self.local_goal_config()

    def local_goal_config(self) -> LocalGoalConfig:
        return LocalGoalConfig(
            scale=self.local_goal_scale,
            margin=self.local_goal_margin,
            clearance=self.local_goal_clearance,
            margin_scale=self.local_goal_margin_scale,
            radius=self.local_goal_radius,
        )


class SFCPlanner(RecedingHorizonPlanner):
    """SFC-MPC policy; `predict`/`reset`/`records`/`last_record` from `RecedingHorizonPlanner`.

    `last_polytope` is the latest `SafePolytope` (world frame), `last_seed` its seed segment.
    """

    def __init__(
        self,
        interface: Any,
        config: SFCMPCConfig | None = None,
        interface_provider: Callable[[], Any] | None = None,
    ) -> None:
        from planners.sh import SHFreeSpace, radius_of_concern

        config = SFCMPCConfig() if config is None else config
        v_max = float(interface.action_scaling.v_max)
        r = float(interface.agent_radius)
        radius = config.region_radius
        if radius is None:
            radius = radius_of_concern(v_max, config.horizon, r)
        self.radius = float(radius)
        self.inflation = r + config.safety_margin
        self._goal_rule = config.local_goal_config()
        goal_radius = self._goal_rule.radius if self._goal_rule.radius is not None else radius
        self._scan_free = ScanFreeDistances(
            interface.lidar.directions,
            r + self._goal_rule.clearance,
            goal_radius,
            self._goal_rule.margin_scale,
        )
        # Only for the escape (SH-MPC's rule): the erosion at the inflation radius.
        self._escape_space = SHFreeSpace(order=0, radius=self.radius, agent_radius=self.inflation)
        self.polytope = PolytopeConstraint(
            self._build_polytope, config.max_faces, config.constraint_margin
        )
        factories = [self.polytope]
        self.bounds = BoundsConstraint(config.bounds_margin) if config.respect_bounds else None
        if self.bounds is not None:
            factories.append(self.bounds)
        super().__init__(interface, config, factories, interface_provider)
        self._step_goal: np.ndarray | None = None
        self.last_seed: np.ndarray | None = None

    def _build_polytope(self, ctx: StepContext) -> SafePolytope:
        """The step's local goal and seed segment, then the polytope among the hits."""
        p0 = np.asarray(ctx.x0[:3], dtype=float)
        if ctx.ranges is not None:
            dirs, free = self._scan_free(ctx.ranges, ctx.rotation)
        else:  # a context without the raw scan (tests): the world-aligned cloud
            rg = np.linalg.norm(ctx.points, axis=1)
            dirs = ctx.points / np.maximum(rg, 1e-12)[:, None]
            free = np.zeros(rg.shape[0])
        goal = ctx.goal
        if self.bounds is not None and self.config.goal_in_bounds and dirs.shape[0]:
            # Free only as far as the flight volume the MPC is held to (the lidar does not
            # see the bounds): seeded or pulled through them, the convex polytope leaves out
            # the way that is open and the drone sits against the bounds.
            lo, hi = self.bounds.box(ctx.interface)
            free = np.minimum(free, box_exit_distance(p0, dirs, lo, hi))
        if self.config.local_goal and dirs.shape[0]:
            rule = self._goal_rule
            goal = local_goal(p0, ctx.goal, dirs, free, rule.scale, rule.margin)
        self._step_goal = goal
        rel = goal - p0
        dist = float(np.linalg.norm(rel))
        u = rel / dist if dist > 1e-9 else np.array([1.0, 0.0, 0.0])
        f_u = float(free[int(np.argmax(dirs @ u))]) if dirs.shape[0] else 0.0
        length = max(min(dist, f_u), self.config.min_seed_length)
        seed_end = p0 + length * u
        self.last_seed = np.stack([p0, seed_end])
        hits = np.asarray(ctx.points, dtype=float)[np.asarray(ctx.hits, dtype=bool)] + p0
        return safe_polytope(
            hits,
            p0,
            seed_end,
            self.inflation,
            self.radius,
            keep_inside=self.config.constraint_margin,
            max_faces=self.config.max_faces,
        )

    def _local_goal(self, ctx: StepContext) -> np.ndarray:
        """The local goal the polytope was seeded towards this step."""
        return ctx.goal if self._step_goal is None else self._step_goal

    def _escape(self, ctx: StepContext, rec) -> np.ndarray | None:
        """SH-MPC's escape (`SHFreeSpace.escape_direction`, within the flight bounds) when a
        hit is within the inflation radius; None otherwise."""
        poly = self.polytope.last_polytope
        if poly is None or poly.status is not DecompStatus.INFEASIBLE:
            return None
        rec.info["escape_direction"] = None
        if not self.config.escape or ctx.ranges is None:
            return np.zeros(3)
        scan = self._escape_space.free_distances(
            self.interface.lidar.directions, ctx.ranges, ctx.rotation
        )
        speed = self.config.escape_speed
        limit = None
        if self.bounds is not None:
            lo, hi = self.bounds.box(self.interface)
            room = box_exit_distance(ctx.x0[:3], scan.directions, lo, hi)
            limit = room - speed * float(self.interface.closed_loop.tau)
        direction, free = self._escape_space.escape_direction(scan, limit)
        if direction is None:
            return np.zeros(3)
        rec.info["escape_direction"] = direction.tolist()
        rec.info["escape_free"] = free
        return speed * direction

    @property
    def last_polytope(self) -> SafePolytope | None:
        return self.polytope.last_polytope


def make_sfc_mpc(env: Any, **config: Any) -> SFCPlanner:
    """Factory registered as "sfc-mpc": reads `env.unwrapped.planner_interface()` only (again
    before every step). Needs the `sfc` extra (pydecomp)."""
    from planners.sfc.polytope import require_pydecomp

    require_pydecomp()
    unwrapped = env.unwrapped
    return SFCPlanner(
        unwrapped.planner_interface(), SFCMPCConfig(**config), unwrapped.planner_interface
    )
