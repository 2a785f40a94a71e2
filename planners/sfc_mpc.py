"""SFC-MPC: the MPC of SH-MPC inside a safe-flight-corridor polytope (Liu et al., RA-L 2017).

Each decision step, through the perception stage (`planners.perception`): the scan's eroded
free distances ("scan_free") -> the lidar local goal (`planners.mpc.local_goal`, the rule
every MPC planner shares, with each ray's free distance also capped at the flight bounds the
MPC keeps to: `sfc.goal_in_bounds`), a seed segment from the drone towards it as long as the
free distance along it allows, and DecompUtil's polytope around the segment (PyPI
``pydecomp``), every face moved in by the agent radius plus `margins.safety`, clipped to the
radius of concern, repaired so that it contains the drone ("sfc", `planners.sfc.perception`)
-> the same model, cost, horizon, solvers and fallbacks as SH-MPC with ``A p <= b -
margins.constraint`` at every knot and intermediate sample (`planners.sfc.constraint`).

Margins as SH-MPC's, from the same `margins` section: `safety` (5 cm) is SH-MPC's erosion
margin beyond the agent radius (here: how far beyond the agent radius each face moves in),
`constraint` (5 cm) its plan margin inside the region's boundary (here: inside each face).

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

from planners.config import knob, section
from planners.mpc.constraints import BoundsConstraint, StepContext, box_exit_distance
from planners.mpc.local_goal import ScanFreeDistances
from planners.mpc.planner import MPCPlannerConfig, RecedingHorizonPlanner
from planners.perception.ellipsoids import ScanFreePart
from planners.sfc.constraint import PolytopeConstraint
from planners.sfc.feasibility import LinearFeasibility
from planners.sfc.perception import SFCPart
from planners.sfc.polytope import DecompStatus, SafePolytope
from planners.sh_mpc import EscapeConfig


@dataclass(frozen=True)
class SFCConfig:
    """The safe-flight-corridor polytope (a section of `SFCMPCConfig`).

    goal_in_bounds: the local goal's free distances (for the seed and the cost) stop at the
    flight bounds (shrunk by the agent radius and margins.bounds), which the lidar does not
    see; a departure from the shared rule (`planners.mpc.local_goal`), which SH-MPC and the
    ellipsoid baselines use unchanged. Without it, seed 1 of NarrowGap with 1.2 m boxes
    (start in line with a box whose outer face touches the bounds) was stuck at every gap
    width: the goal pointed round the outside of the box, through the bounds, so the
    polytope (or the cost) left out the gap. Measured against the shared rule
    (``sfc.goal_in_bounds=false``) on NarrowGap with 1.2 m boxes at 0.8 and 1.2 m gaps,
    Corridor and Window, seeds 0-3 (docs/bench/sfc_sweep/goal_rule): 16/16 against 14/16
    (seed 1 of both gaps stuck with the shared rule; the other 14 alike in time to goal), so it
    stays on.

    screen: after a failed primary solve, test the step's LP relaxation
    (`planners.sfc.feasibility`: SFC-MPC's problem is convex, so an infeasible LP proves
    that no acceptable plan exists) and, when it is infeasible, skip the cold retry and
    Ipopt (the checked fallback flies, as it would after they failed). Where the MPC was
    infeasible the chain had taken about 0.3 s of CPU per step (Ipopt's 100 iterations).

    braking_time (s): every face the polytope's repair moves or adds leaves the drone
    ``margins.constraint + braking_time * max(0, n . v)`` inside (n the face's unit normal,
    v the measured velocity): the distance a first-order velocity loop of that time
    constant needs to stop the velocity component into the face. None (the default): the
    closed loop's own ``tau`` (0.42 s for the default drone); 0: the repair leaves only
    ``margins.constraint``, which left the MPC infeasible by construction while the drone
    flew into a repaired face (Forest seed 31, 16 failed solves and a collision:
    docs/bench/sfc_sweep/forest31.md).

    margin_scale: SH-MPC's angular-resolution margin on the polytope (`planners.sfc.
    polytope`, step 5): every face's slack at the drone shortened by ``scale * slack *
    delta``, as SH-MPC shortens each free distance (`planners.sh.preprocess.
    angular_margin`), so the two free-space models get the same margin for the gaps
    between rays; delta is the median over the lidar's rays of the angle to the 4th-nearest
    ray (SH-MPC's per-ray spacing, 0.113-0.136 rad for the default lidar, median 0.122; the
    median is what SH-MPC uses for directions that are not rays, its sphere points). None (the
    default): SH-MPC's own `margin_scale` (`planners.sh.SHFreeSpace`: 2.5, calibrated on the
    env's lidar), so the two stay equal if it is recalibrated; 0: off (in
    Forest seed 31 the plan, 0.30 m from every hit, was then 0.233 m from the real tree).
    """

    region_radius: float | None = knob(
        None, "m", "radius of concern R (None: v_max * horizon + agent radius), the clip"
    )
    max_faces: int = knob(32, "", "polytope faces the MPC holds (more: nearest kept, truncated)")
    min_seed_length: float = knob(0.1, "m", "shortest seed segment towards the local goal")
    goal_in_bounds: bool = knob(
        True, "-", "the local goal's free distances stop at the flight bounds (see the doc)"
    )
    screen: bool = knob(
        True, "-", "skip retry and Ipopt when the step's LP relaxation is infeasible"
    )
    braking_time: float | None = knob(
        None, "s", "braking room of repaired faces, x max(0, n.v) (None: closed-loop tau; 0 off)"
    )
    margin_scale: float | None = knob(
        None, "", "angular-resolution margin on the faces' slack (None: SH-MPC's; 0 off)"
    )

    def __post_init__(self) -> None:
        if self.region_radius is not None and not self.region_radius > 0:
            raise ValueError(f"sfc.region_radius must be > 0 m, got {self.region_radius!r}")
        if int(self.max_faces) != self.max_faces or self.max_faces < 14:
            raise ValueError(f"sfc.max_faces must be an integer >= 14, got {self.max_faces!r}")
        if not (np.isfinite(self.min_seed_length) and self.min_seed_length > 0):
            raise ValueError(f"sfc.min_seed_length must be > 0 m, got {self.min_seed_length!r}")
        bt = self.braking_time
        if bt is not None and not (np.isfinite(bt) and bt >= 0):
            raise ValueError(f"sfc.braking_time must be >= 0 s or None, got {bt!r}")
        ms = self.margin_scale
        if ms is not None and not (np.isfinite(ms) and ms >= 0):
            raise ValueError(f"sfc.margin_scale must be >= 0 or None, got {ms!r}")


@dataclass(frozen=True)
class SFCMPCConfig(MPCPlannerConfig):
    """SFC-MPC settings: the common MPC sections (`MPCPlannerConfig`: mpc, solver,
    local_goal, margins) plus `sfc` (the polytope) and `escape` (SH-MPC's `EscapeConfig`,
    used when a hit is within the inflation radius)."""

    sfc: SFCConfig = section(SFCConfig, "safe-flight-corridor polytope")
    escape: EscapeConfig = section(EscapeConfig, "escape when a hit is within the inflation")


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
        radius = config.sfc.region_radius
        if radius is None:
            radius = radius_of_concern(v_max, config.horizon, r)
        self.radius = float(radius)
        self.inflation = r + config.margins.safety
        bt = config.sfc.braking_time
        self.braking_time = float(interface.closed_loop.tau) if bt is None else float(bt)
        ms = config.sfc.margin_scale
        self.margin_scale = float(SHFreeSpace.margin_scale if ms is None else ms)
        rule = config.local_goal
        goal_radius = rule.radius if rule.radius is not None else radius
        scan_free = ScanFreeDistances(
            interface.lidar.directions, self.inflation, goal_radius, rule.margin_scale
        )
        self.scan_part = ScanFreePart(scan_free)
        self.bounds = BoundsConstraint(config.margins.bounds) if config.respect_bounds else None
        self.sfc_part = SFCPart(
            self.inflation,
            self.radius,
            config.margins.constraint,
            config.sfc.max_faces,
            config.sfc.min_seed_length,
            rule.scale,
            config.margins.constraint,
            use_local_goal=rule.enabled,
            scan_part=self.scan_part.name,
            bounds=self.bounds if config.sfc.goal_in_bounds else None,
            braking_time=self.braking_time,
            spacing=float(np.median(scan_free.spacing)),
            margin_scale=self.margin_scale,
        )
        # Only for the escape (SH-MPC's rule): the erosion at the inflation radius.
        self._escape_space = SHFreeSpace(order=0, radius=self.radius, agent_radius=self.inflation)
        self.polytope = PolytopeConstraint(
            config.sfc.max_faces, config.margins.constraint, part=self.sfc_part.name
        )
        factories = [self.polytope]
        if self.bounds is not None:
            factories.append(self.bounds)
        parts = [self.scan_part, self.sfc_part]
        super().__init__(interface, config, factories, interface_provider, parts)
        self.feasibility = None
        if config.sfc.screen:
            self.feasibility = LinearFeasibility(self.problem, config.solver.tol)
            self.solver.screen = self.feasibility.infeasible

    def _local_goal(self, ctx: StepContext, rec=None) -> np.ndarray:
        """The local goal the polytope was seeded towards (the percept's "sfc" part)."""
        return ctx.parts[self.sfc_part.name].local_goal

    def _escape(self, ctx: StepContext, rec) -> np.ndarray | None:
        """SH-MPC's escape (`SHFreeSpace.escape_direction`, within the flight bounds) when a
        hit is within the inflation radius; None otherwise."""
        poly = self.polytope.polytope(ctx)
        if poly is None or poly.status is not DecompStatus.INFEASIBLE:
            return None
        rec.info["escape_direction"] = None
        if not self.config.escape.enabled or ctx.ranges is None:
            return np.zeros(3)
        scan = self._escape_space.free_distances(
            self.interface.lidar.directions, ctx.ranges, ctx.rotation
        )
        speed = self.config.escape.speed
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

    def _sfc(self):
        if self.last_percept is None:
            return None
        return self.last_percept.parts.get(self.sfc_part.name)

    @property
    def last_polytope(self) -> SafePolytope | None:
        """The latest step's polytope (from `last_percept`); None before the first step."""
        sfc = self._sfc()
        return None if sfc is None else sfc.polytope

    @property
    def last_seed(self) -> np.ndarray | None:
        """The latest step's seed segment (2, 3) (world, m); None before the first step."""
        sfc = self._sfc()
        return None if sfc is None else sfc.seed


def make_sfc_mpc(env: Any, config: SFCMPCConfig | None = None) -> SFCPlanner:
    """Factory registered as "sfc-mpc" (works on a fresh env): reads
    `env.unwrapped.planner_interface()` only (again before every step). Needs the `sfc`
    extra (pydecomp)."""
    from planners.sfc.polytope import require_pydecomp

    require_pydecomp()
    unwrapped = env.unwrapped
    return SFCPlanner(unwrapped.planner_interface(), config, unwrapped.planner_interface)
