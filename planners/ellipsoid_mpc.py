"""Ellipsoid MPC baselines: the SH-MPC's model, cost, horizon and solvers, other constraint.

Each obstacle becomes its bounding ellipsoid inflated by the agent radius
(`planners.ellipsoid.geometry`), from the env's obstacle list (`source="oracle"`,
default) or from clusters of the lidar cloud (`source="lidar"`); the nearest
`max_obstacles` enter the MPC as one of three constraints
(`planners.ellipsoid.constraints`):

    planners.make("ellipsoid-disjunctive", env)   # smooth polytope disjunction (default)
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

from planners.ellipsoid.constraints import (
    DisjunctiveConstraint,
    EllipsoidConstraint,
    TangentConstraint,
)
from planners.ellipsoid.geometry import FACE_SETS, Inflation
from planners.ellipsoid.sources import EllipsoidSource, LidarClustering, SourceKind
from planners.mpc.constraints import BoundsConstraint
from planners.mpc.local_goal import LocalGoalConfig, ScanFreeDistances, local_goal
from planners.mpc.planner import MPCPlannerConfig, RecedingHorizonPlanner


@dataclass(frozen=True)
class EllipsoidMPCConfig(MPCPlannerConfig):
    """Ellipsoid-baseline settings: the common MPC fields (`MPCPlannerConfig`) plus

    source: "oracle" (env obstacles, current poses) or "lidar" (clustered cloud).
    max_obstacles: K nearest ellipsoids constrained per step. inflation: "axes"
    (semi-axes + r, the papers' choice) or "minkowski" (a provable outer bound).
    cluster_radius (m), spacing_factor, min_points, floor_height (m), min_half_extent (m),
    assumed_half_depth (m): lidar clustering (`LidarClustering`). respect_bounds /
    bounds_margin (m): as SH-MPC.
    local_goal: steer the cost towards the lidar local goal (`planners.mpc.local_goal`, the
    rule SH-MPC uses, on by default like SH-MPC's, so only the constraint differs);
    local_goal_scale, local_goal_margin (m), local_goal_clearance (m, extra erosion
    beyond the agent radius), local_goal_margin_scale (angular margin), local_goal_radius
    (m, None: v_max * horizon + r): `LocalGoalConfig`'s fields, at SH-MPC's values.
    """

    source: SourceKind = SourceKind.ORACLE
    max_obstacles: int = 8
    inflation: Inflation = Inflation.AXES
    # Flat copies of the nested settings, so that planners.make(..., **kwargs) reaches them;
    # their defaults are those of LidarClustering and LocalGoalConfig.
    cluster_radius: float = LidarClustering.cluster_radius
    spacing_factor: float = LidarClustering.spacing_factor
    min_points: int = LidarClustering.min_points
    floor_height: float = LidarClustering.floor_height
    min_half_extent: float = LidarClustering.min_half_extent
    assumed_half_depth: float = LidarClustering.assumed_half_depth
    local_goal_margin: float = LocalGoalConfig.margin
    local_goal_clearance: float = LocalGoalConfig.clearance
    local_goal_margin_scale: float = LocalGoalConfig.margin_scale
    local_goal_radius: float | None = LocalGoalConfig.radius

    def __post_init__(self) -> None:
        super().__post_init__()
        self.ellipsoid_source()  # validates the source fields
        self.local_goal_config()

    def local_goal_config(self) -> LocalGoalConfig:
        return LocalGoalConfig(
            scale=self.local_goal_scale,
            margin=self.local_goal_margin,
            clearance=self.local_goal_clearance,
            margin_scale=self.local_goal_margin_scale,
            radius=self.local_goal_radius,
        )

    def ellipsoid_source(self) -> EllipsoidSource:
        clustering = LidarClustering(
            cluster_radius=self.cluster_radius,
            spacing_factor=self.spacing_factor,
            min_points=self.min_points,
            floor_height=self.floor_height,
            min_half_extent=self.min_half_extent,
            assumed_half_depth=self.assumed_half_depth,
        )
        return EllipsoidSource(self.source, self.max_obstacles, self.inflation, clustering)


@dataclass(frozen=True)
class DisjunctiveMPCConfig(EllipsoidMPCConfig):
    """`EllipsoidMPCConfig` plus the disjunctive constraint's fields.

    alpha: log-sum-exp sharpness (1/m; conservative by at most log(F)/alpha m).
    face_set: polytope face directions (`geometry.FACE_SETS`). sigma: position
    covariance (m^2), a (3, 3) nested tuple / array, or None (deterministic, default).
    delta: risk bound per obstacle for the chance tightening (used when sigma is set).
    """

    alpha: float = 100.0
    face_set: str = "box-edges"
    sigma: Any = None
    delta: float = 0.05

    def __post_init__(self) -> None:
        super().__post_init__()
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
        if config.respect_bounds:
            factories.append(BoundsConstraint(config.bounds_margin))
        super().__init__(interface, config, factories, interface_provider)
        self._goal_rule = config.local_goal_config()
        self._scan_free = None
        if config.local_goal:
            r = float(interface.agent_radius)
            radius = self._goal_rule.radius
            if radius is None:
                radius = self.v_max * config.horizon + r
            self._scan_free = ScanFreeDistances(
                interface.lidar.directions,
                r + self._goal_rule.clearance,
                radius,
                self._goal_rule.margin_scale,
            )

    def _local_goal(self, ctx) -> np.ndarray:
        """SH-MPC's lidar local goal (`planners.mpc.local_goal`), or the goal when off or
        when the step has no raw scan."""
        if self._scan_free is None or ctx.ranges is None:
            return ctx.goal
        dirs, free = self._scan_free(ctx.ranges, ctx.rotation)
        rule = self._goal_rule
        return local_goal(ctx.x0[:3], ctx.goal, dirs, free, rule.scale, rule.margin)

    @property
    def last_ellipsoids(self):
        return self.constraint.last_ellipsoids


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
        constraint = DisjunctiveConstraint(
            cfg.ellipsoid_source(), cfg.alpha, cfg.face_set, cfg.sigma, cfg.delta
        )
    elif kind == "ellipsoid":
        cfg = EllipsoidMPCConfig() if config is None else config
        constraint = EllipsoidConstraint(cfg.ellipsoid_source())
    elif kind == "tangent":
        cfg = EllipsoidMPCConfig() if config is None else config
        constraint = TangentConstraint(cfg.ellipsoid_source(), _n_samples(cfg))
    else:
        raise ValueError(f"unknown ellipsoid baseline {kind!r}")
    return EllipsoidPlanner(interface, cfg, constraint, provider)


def _from_env(kind: str, env: Any, config_cls, config: dict) -> EllipsoidPlanner:
    unwrapped = env.unwrapped
    return ellipsoid_planner(
        kind, unwrapped.planner_interface(), config_cls(**config), unwrapped.planner_interface
    )


def make_ellipsoid_disjunctive(env: Any, **config: Any) -> EllipsoidPlanner:
    """Factory registered as "ellipsoid-disjunctive"."""
    return _from_env("disjunctive", env, DisjunctiveMPCConfig, config)


def make_ellipsoid_mpc(env: Any, **config: Any) -> EllipsoidPlanner:
    """Factory registered as "ellipsoid-mpc"."""
    return _from_env("ellipsoid", env, EllipsoidMPCConfig, config)


def make_ellipsoid_tangent(env: Any, **config: Any) -> EllipsoidPlanner:
    """Factory registered as "ellipsoid-tangent" (and "halfspace-mpc", the issue's name)."""
    return _from_env("tangent", env, EllipsoidMPCConfig, config)
