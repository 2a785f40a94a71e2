"""SH-MPC: receding-horizon MPC inside the spherical-harmonic free space (Patrick & Bakolas).

Each decision step: lidar scan -> SH free-space fit (`planners.sh.SHFreeSpace`,
default order 4, radius of concern v_max * horizon + agent radius, geometric
erosion by the agent radius plus the angular margin), computed in the lidar's
fixed body-frame pattern and rotated exactly to world-aligned axes -> MPC with
the star-convex constraint at knots and intermediate samples
(`planners.mpc.sh_constraint`) -> first input as action. If the fit is
INFEASIBLE (the drone is already within the eroded radius of a point), the MPC
is skipped and the drone backs away (`escape`).

    planner = planners.make("sh-mpc", env, horizon=2.0, steps=4, solver="sqp-qpoases")
    action, _ = planner.predict(obs)
    planner.last_record.solve_ms, planner.last_record.fallback
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.mpc.constraints import BoundsConstraint, box_exit_distance
from planners.mpc.local_goal import local_goal
from planners.mpc.planner import MPCPlannerConfig, RecedingHorizonPlanner
from planners.mpc.sh_constraint import SHConstraint


@dataclass(frozen=True)
class SHMPCConfig(MPCPlannerConfig):
    """SH-MPC settings: the common MPC fields (see `MPCPlannerConfig`) plus

    sh_order: SH degree L. region_radius: radius of concern (m); None means
    v_max * horizon + agent radius. eps: smoothing length of the constraint's
    direction (m). fit_options: extra keyword arguments for `SHFreeSpace`
    (e.g. {"margin_scale": 1.0, "solver": "daqp"}), as a tuple of (key, value)
    pairs or a dict. respect_bounds: also keep every sample inside the env's
    bounds shrunk by the agent radius plus bounds_margin (m) (`BoundsConstraint`).
    constraint_margin (m): plans keep this far inside the region's boundary (a
    centre exactly on the eroded boundary makes the next region collapse along the
    wall). safety_margin (m): extra clearance added to the agent radius for the erosion
    (the constraint is tight at the optimum; without it the drone grazes walls and
    the next scan reads as an intrusion). local_goal: when the goal lies outside
    the fitted region, turn it (same distance) towards the ray whose eroded free
    point (free distance x local_goal_scale) comes nearest the goal: the raw rays
    see a gap the order-L region smooths over. A
    departure from the paper's plain cost that avoids stalling in front of walls.
    escape: when the fit reports INFEASIBLE (the centre is already within the eroded
    radius of a measured point, so no region exists), skip the MPC and fly at
    escape_speed (m/s) along the measured direction that moves away from every
    intruding point and has the largest free distance once they are ignored
    (`SHFreeSpace.escape_direction`), among those that leave room to stop inside the bounds
    when respect_bounds; stop if there is none (with obstacle_speed > 0, where stopping is
    not safe, take the best direction out of the bounds first: `escape_leaves_bounds` in
    the record). escape=False: stop.
    obstacle_speed (m/s): an assumed bound on how fast obstacles move (0, the default, is the
    paper's static world). When > 0, three things guard against an obstacle that moved since
    the scan: (1) the erosion grows by obstacle_speed * obstacle_lead_time (s), so every
    planned position keeps that much more (Euclidean) clearance from every measured point,
    even a drone holding still; (2) a plan sample t s ahead must keep obstacle_speed *
    min(t, obstacle_growth_horizon) (s) more radial margin inside the region
    (`SHConstraint`'s growth), so plans do not count on space an obstacle may take by then;
    (3) the escape flies at escape_speed + obstacle_speed, to outrun such an obstacle.
    Replanning every decision step keeps all of it current; it is a margin, not a
    prediction (no obstacle velocities are estimated).
    """

    sh_order: int = 4
    region_radius: float | None = None
    eps: float = 1e-3
    fit_options: Any = ()
    safety_margin: float = 0.05
    constraint_margin: float = 0.05
    escape: bool = True
    escape_speed: float = 0.3
    obstacle_speed: float = 0.0
    obstacle_lead_time: float = 0.25
    obstacle_growth_horizon: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if int(self.sh_order) != self.sh_order or self.sh_order < 0:
            raise ValueError(f"sh_order must be a non-negative integer, got {self.sh_order!r}")
        if self.region_radius is not None and not self.region_radius > 0:
            raise ValueError(f"region_radius must be > 0 m, got {self.region_radius!r}")
        if not (np.isfinite(self.eps) and self.eps > 0):
            raise ValueError(f"eps must be > 0 m, got {self.eps!r}")
        if not (np.isfinite(self.safety_margin) and self.safety_margin >= 0):
            raise ValueError(f"safety_margin must be >= 0 m, got {self.safety_margin!r}")
        if not (np.isfinite(self.escape_speed) and self.escape_speed > 0):
            raise ValueError(f"escape_speed must be > 0 m/s, got {self.escape_speed!r}")
        if not (np.isfinite(self.obstacle_speed) and self.obstacle_speed >= 0):
            raise ValueError(f"obstacle_speed must be >= 0 m/s, got {self.obstacle_speed!r}")
        for name in ("obstacle_lead_time", "obstacle_growth_horizon"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0 s, got {value!r}")
        opts = dict(self.fit_options)
        object.__setattr__(self, "fit_options", tuple(sorted(opts.items())))

    @property
    def moving_obstacle_margin(self) -> float:
        """Extra erosion (m) for obstacles moving up to obstacle_speed: speed x lead time."""
        return self.obstacle_speed * self.obstacle_lead_time


class SHMPCPlanner(RecedingHorizonPlanner):
    """SH-MPC policy; `predict`/`reset`/`records`/`last_record` from `RecedingHorizonPlanner`.

    `free_space` is the `SHFreeSpace` estimator; `last_region` the latest `SHRegion`
    (drone-centred, world-aligned), fitted at the position in `last_record.plan`'s step.
    """

    def __init__(
        self,
        interface: Any,
        config: SHMPCConfig | None = None,
        interface_provider: Callable[[], Any] | None = None,
    ) -> None:
        from planners.sh import SHFreeSpace, radius_of_concern

        config = SHMPCConfig() if config is None else config
        v_max = float(interface.action_scaling.v_max)
        r_agent = float(interface.agent_radius)
        radius = config.region_radius
        if radius is None:
            radius = radius_of_concern(v_max, config.horizon, r_agent)
        self.free_space = SHFreeSpace(
            order=config.sh_order,
            radius=radius,
            agent_radius=r_agent + config.safety_margin + config.moving_obstacle_margin,
            **dict(config.fit_options),
        )
        self.free_space.prepare(interface.lidar.directions)  # pattern tables, off the loop
        self.sh_constraint = SHConstraint(
            config.sh_order,
            self._fit,
            eps=config.eps,
            shrink=config.constraint_margin,
            growth=config.obstacle_speed,
            growth_horizon=config.obstacle_growth_horizon,
        )
        factories = [self.sh_constraint]
        self.bounds = BoundsConstraint(config.bounds_margin) if config.respect_bounds else None
        if self.bounds is not None:
            factories.append(self.bounds)
        super().__init__(interface, config, factories, interface_provider)

    def _fit(self, points: np.ndarray, ctx: Any):
        """The region for this step: from the lidar's fixed body pattern when the context
        has the raw scan (cached pattern work), else from the world-aligned cloud."""
        if ctx is not None and ctx.ranges is not None and ctx.rotation is not None:
            dirs = self.interface.lidar.directions
            return self.free_space.fit_directions(dirs, ctx.ranges, ctx.rotation)
        return self.free_space.fit(points)

    def _escape(self, ctx, rec):
        from planners.sh import FitStatus

        region = self.sh_constraint.last_region
        if region is None or region.status is not FitStatus.INFEASIBLE:
            return None
        rec.info["escape_direction"] = None
        if not self.config.escape or region.scan is None:
            return np.zeros(3)
        speed = self.config.escape_speed + self.config.obstacle_speed
        limit = None
        if self.bounds is not None:
            # Never escape out of the flight bounds: a direction must leave room to stop
            # (the closed loop's first-order lag runs on about speed x tau).
            lo, hi = self.bounds.box(self.interface)
            room = box_exit_distance(ctx.x0[:3], region.scan.directions, lo, hi)
            limit = room - speed * float(self.interface.closed_loop.tau)
        direction, free = self.free_space.escape_direction(region.scan, limit)
        rec.info["escape_leaves_bounds"] = False
        if direction is None and limit is not None and self.config.obstacle_speed > 0:
            # Cornered against the bounds: stopping is safe only if nothing moves, so with
            # moving obstacles assumed, crossing the (virtual) bounds beats being hit.
            direction, free = self.free_space.escape_direction(region.scan)
            rec.info["escape_leaves_bounds"] = direction is not None
        if direction is None:
            return np.zeros(3)
        rec.info["escape_direction"] = direction.tolist()
        rec.info["escape_free"] = free
        return speed * direction

    def _local_goal(self, ctx):
        """The shared lidar local-goal rule (`planners.mpc.local_goal`) on the fit's own
        erosion (`region.scan`, no second pass over the rays), with the region's radius as
        the free distance towards the goal."""
        region = self.sh_constraint.last_region
        free = None if region is None else region.scan
        if not self.config.local_goal or free is None or free.directions.shape[0] == 0:
            return ctx.goal
        p0 = np.asarray(ctx.x0[:3], dtype=float)
        rel = ctx.goal - p0
        dist = float(np.linalg.norm(rel))
        if dist < 1e-9:
            return ctx.goal
        r_goal = float(np.asarray(region.radius((rel / dist)[None])).ravel()[0])
        room = free.free
        if self.bounds is not None:  # a ray's free length ends at the flight bounds too
            lo, hi = self.bounds.box(self.interface)
            room = np.minimum(room, box_exit_distance(p0, free.directions, lo, hi))
        return local_goal(
            p0,
            ctx.goal,
            free.directions,
            room,
            scale=self.config.local_goal_scale,
            margin=self.config.constraint_margin,
            goal_free=r_goal,
        )

    @property
    def last_region(self):
        return self.sh_constraint.last_region


def make_sh_mpc(env: Any, **config: Any) -> SHMPCPlanner:
    """Factory registered as "sh-mpc": reads `env.unwrapped.planner_interface()` only (again
    before every step: the bounds can change between episodes)."""
    unwrapped = env.unwrapped
    return SHMPCPlanner(
        unwrapped.planner_interface(), SHMPCConfig(**config), unwrapped.planner_interface
    )


# The built-in Dynamic scenario's default top obstacle speed (`DynamicParams.speed_max`).
MOVING_OBSTACLE_SPEED = 0.8  # m/s


def make_sh_mpc_moving(env: Any, **config: Any) -> SHMPCPlanner:
    """Factory registered as "sh-mpc-moving": SH-MPC with the moving-obstacle margins for
    obstacles up to 0.8 m/s (`SHMPCConfig.obstacle_speed`; override it like any field)."""
    config.setdefault("obstacle_speed", MOVING_OBSTACLE_SPEED)
    return make_sh_mpc(env, **config)
