"""Ellipsoid MPC baselines: the SH-MPC's model, cost, horizon and solvers, other constraint.

Each obstacle becomes its bounding ellipsoid inflated by the agent radius
(`planners.ellipsoid.geometry`), from the env's obstacle list (`perception.kind="oracle"`,
default) or from clusters of the lidar cloud (`perception.kind="lidar"`); the nearest
`max_obstacles` enter the MPC as one of three constraints
(`planners.ellipsoid.constraints`):

    planners.make("ellipsoid-disjunctive", env)   # smooth polytope disjunction
    planners.make("ellipsoid-mpc", env)           # (p - c)' E (p - c) >= 1
    planners.make("ellipsoid-tangent", env)       # tangent half-spaces (also "halfspace-mpc")

The cost pulls towards SH-MPC's lidar local goal (`planners.mpc.local_goal`, config
`local_goal`, on by default): when the goal is beyond the eroded free space measured
towards it, it is turned, at the same distance, towards the ray whose free point comes
nearest it. Without it the baselines stall in front of a box that sits in line with
the goal (NarrowGap) even where the gap is open for them; with it the comparison
differs only in the constraint.

`predict`, `reset`, `records` and `last_record` come from `RecedingHorizonPlanner`.
Built from an env, the planner re-reads `env.unwrapped.planner_interface()` (plain
data) every step, so the oracle sees each episode's obstacles at their current poses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.config import knob, section
from planners.ellipsoid.constraints import (
    DisjunctiveConstraint,
    EllipsoidConstraint,
    TangentConstraint,
)
from planners.ellipsoid.geometry import FACE_SETS
from planners.ellipsoid.sources import EllipsoidSource
from planners.guide import guide_goal, ray_radius
from planners.mpc.constraints import BoundsConstraint, box_exit_distance
from planners.mpc.local_goal import ScanFreeDistances, local_goal
from planners.mpc.planner import MPCPlannerConfig, RecedingHorizonPlanner
from planners.perception.ellipsoids import EllipsoidPart, ScanFreePart


@dataclass(frozen=True)
class EllipsoidMPCConfig(MPCPlannerConfig):
    """Ellipsoid-baseline settings: the common MPC sections (`MPCPlannerConfig`) plus

    perception: where the ellipsoids come from (`EllipsoidSource`: kind "oracle" / "lidar",
    max_obstacles, inflation, and its lidar `clustering` section). Equal footing with
    SH-MPC and SFC-MPC: every ellipsoid is inflated (a true Minkowski outer bound by
    default) by the agent radius plus margins.safety plus margins.constraint, the clearance
    SH-MPC keeps (its erosion by r + margins.safety, its plans margins.constraint inside the
    region). The local goal (on by default like SH-MPC's, so only the constraint differs)
    erodes the scan by the agent radius plus margins.safety and keeps margins.constraint.
    """

    perception: EllipsoidSource = section(EllipsoidSource, "ellipsoid source (perception)")

    def ellipsoid_source(self) -> EllipsoidSource:
        return self.perception


@dataclass(frozen=True)
class DisjunctiveConfig:
    """The disjunctive constraint (a section of `DisjunctiveMPCConfig`)."""

    alpha: float = knob(100.0, "1/m", "log-sum-exp sharpness (conservative by <= log(F)/alpha)")
    face_set: str = knob("box-edges", "-", "polytope face directions (geometry.FACE_SETS)")
    sigma: Any = knob(None, "m^2", "position covariance (3, 3) or None (deterministic)")
    delta: float = knob(0.05, "", "risk bound per obstacle for the chance tightening")

    def __post_init__(self) -> None:
        if not (np.isfinite(self.alpha) and self.alpha > 0):
            raise ValueError(f"alpha must be > 0 (1/m), got {self.alpha!r}")
        if self.face_set not in FACE_SETS:
            raise ValueError(f"face_set must be one of {FACE_SETS}, got {self.face_set!r}")
        if not (0.0 < self.delta < 0.5):
            raise ValueError(f"delta must be in (0, 0.5), got {self.delta!r}")
        if self.sigma is not None:
            s = np.asarray(self.sigma, dtype=float)
            if s.shape != (3, 3):
                raise ValueError(f"sigma must be (3, 3), got shape {s.shape}")
            object.__setattr__(self, "sigma", tuple(map(tuple, s.tolist())))


@dataclass(frozen=True)
class DisjunctiveMPCConfig(EllipsoidMPCConfig):
    """`EllipsoidMPCConfig` plus the `disjunctive` section (`DisjunctiveConfig`)."""

    disjunctive: DisjunctiveConfig = section(DisjunctiveConfig, "disjunctive constraint")


class EllipsoidPlanner(RecedingHorizonPlanner):
    """An ellipsoid baseline; `constraint` is its factory (`last_ellipsoids` for plots).

    interface_provider: see `RecedingHorizonPlanner`.
    """

    def __init__(
        self,
        interface: Any,
        config: EllipsoidMPCConfig,
        constraint,
        interface_provider: Callable[[], Any] | None = None,
    ) -> None:
        self.constraint = constraint
        factories = [constraint]
        self.bounds = BoundsConstraint(config.margins.bounds) if config.respect_bounds else None
        if self.bounds is not None:
            factories.append(self.bounds)
        self._goal_rule = config.local_goal
        parts: list = [EllipsoidPart(constraint.source, constraint.part, constraint.clearance)]
        self.scan_part = None
        if config.local_goal.enabled:
            r = float(interface.agent_radius)
            radius = self._goal_rule.radius
            if radius is None:
                radius = float(interface.action_scaling.v_max) * config.mpc.horizon + r
            scan_free = ScanFreeDistances(
                interface.lidar.directions,
                r + config.margins.safety,
                radius,
                self._goal_rule.margin_scale,
            )
            self.scan_part = ScanFreePart(scan_free)
            parts.append(self.scan_part)
        super().__init__(interface, config, factories, interface_provider, parts)

    def _local_goal(self, ctx, rec=None) -> np.ndarray:
        """With the guide (guide.enabled): the farthest guide-path point inside the eroded
        lidar free space (`planners.guide.ray_radius`). Otherwise, or when no path point is
        inside: SH-MPC's lidar local goal (`planners.mpc.local_goal`) on the percept's free
        distances, each ending at the flight bounds as SH-MPC's and SFC-MPC's do (else a
        ray past a pillar's outer side, out of the bounds, reads as free and the drone
        parks against the invisible bound); the goal when off or when the step has no raw
        scan."""
        scan = None if self.scan_part is None else ctx.parts.get(self.scan_part.name)
        if scan is None:
            return ctx.goal
        dirs, free = scan
        scale, margin = self._goal_rule.scale, self.config.margins.constraint
        step = ctx.parts.get("guide")
        if step is not None:
            radius = ray_radius(dirs, free)
            lg = guide_goal(step, ctx.x0[:3], ctx.goal, radius, margin, self.config.guide, rec)
            if lg is not None:
                return lg
        if self.bounds is not None:
            lo, hi = self.bounds.box(self.interface)
            free = np.minimum(free, box_exit_distance(np.asarray(ctx.x0[:3], float), dirs, lo, hi))
        return local_goal(ctx.x0[:3], ctx.goal, dirs, free, scale, margin)

    @property
    def last_ellipsoids(self) -> list:
        """The latest step's ellipsoids (from `last_percept`); [] before the first step."""
        if self.last_percept is None:
            return []
        return self.constraint.ellipsoids(self.last_percept)


def _clearance(config: MPCPlannerConfig) -> float:
    """m beyond the agent radius every ellipsoid is grown by: the shared margins."""
    return float(config.margins.safety + config.margins.constraint)


def _n_samples(config: MPCPlannerConfig) -> int:
    return config.mpc_config().n_samples  # the horizon's samples and the braking segment's


def ellipsoid_planner(
    kind: str, interface: Any, config: EllipsoidMPCConfig | None = None, provider=None
) -> EllipsoidPlanner:
    """Build the baseline `kind` ("disjunctive", "ellipsoid", "tangent") over an interface."""
    if kind == "disjunctive":
        cfg = DisjunctiveMPCConfig() if config is None else config
        if not isinstance(cfg, DisjunctiveMPCConfig):
            raise ValueError("the disjunctive baseline needs a DisjunctiveMPCConfig")
        d = cfg.disjunctive
        constraint = DisjunctiveConstraint(
            cfg.ellipsoid_source(), d.alpha, d.face_set, d.sigma, d.delta, _clearance(cfg)
        )
    elif kind == "ellipsoid":
        cfg = EllipsoidMPCConfig() if config is None else config
        constraint = EllipsoidConstraint(cfg.ellipsoid_source(), _clearance(cfg))
    elif kind == "tangent":
        cfg = EllipsoidMPCConfig() if config is None else config
        constraint = TangentConstraint(cfg.ellipsoid_source(), _n_samples(cfg), _clearance(cfg))
    else:
        raise ValueError(f"unknown ellipsoid baseline {kind!r}")
    return EllipsoidPlanner(interface, cfg, constraint, provider)


def _from_env(kind: str, env: Any, config: EllipsoidMPCConfig | None) -> EllipsoidPlanner:
    unwrapped = env.unwrapped
    return ellipsoid_planner(
        kind, unwrapped.planner_interface(), config, unwrapped.planner_interface
    )


def make_ellipsoid_disjunctive(env: Any, config: DisjunctiveMPCConfig | None = None):
    """Factory registered as "ellipsoid-disjunctive" (works on a fresh env)."""
    return _from_env("disjunctive", env, config)


def make_ellipsoid_mpc(env: Any, config: EllipsoidMPCConfig | None = None):
    """Factory registered as "ellipsoid-mpc" (works on a fresh env)."""
    return _from_env("ellipsoid", env, config)


def make_ellipsoid_tangent(env: Any, config: EllipsoidMPCConfig | None = None):
    """Factory registered as "ellipsoid-tangent" (and "halfspace-mpc", the issue's name)."""
    return _from_env("tangent", env, config)
