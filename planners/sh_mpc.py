"""SH-MPC: receding-horizon MPC inside the spherical-harmonic free space (Patrick & Bakolas).

Each decision step: lidar scan -> SH free-space fit (`planners.sh.SHFreeSpace`,
default order 4, radius of concern v_max * horizon + agent radius, geometric
erosion by the agent radius plus the angular margin), computed in the lidar's
fixed body-frame pattern and rotated exactly to world-aligned axes -> MPC with
the star-convex constraint at knots and intermediate samples
(`planners.mpc.sh_constraint`) -> first input as action. If the fit is
INFEASIBLE (the drone is already within the eroded radius of a point), the MPC
is skipped and the drone backs away (`escape`).

    planner = planners.make("sh-mpc", env, **{"mpc.horizon": 2.0, "sh.order": 4})
    action, _ = planner.predict(obs)
    planner.last_record.solve_ms, planner.last_record.fallback
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.config import knob, section
from planners.guide import guide_goal
from planners.mpc.constraints import BoundsConstraint, box_exit_distance
from planners.mpc.fallback import Fallback
from planners.mpc.local_goal import local_goal
from planners.mpc.model import transition
from planners.mpc.planner import MPCPlannerConfig, RecedingHorizonPlanner
from planners.mpc.sh_constraint import SHConstraint
from planners.mpc.track_constraint import TrackConstraint
from planners.mpc.track_escape import predicted_scores, qualified, static_safe_direction
from planners.perception.sh import SHRegionPart
from planners.perception.tracks import TrackerConfig, TrackerPart, TruthTracksPart


@dataclass(frozen=True)
class SHConfig:
    """The SH free-space fit and constraint (a section of `SHMPCConfig`).

    order: SH degree L. region_radius: radius of concern (m); None means v_max * horizon +
    agent radius. eps: smoothing length of the constraint's direction (m). fit_options:
    extra keyword arguments for `planners.sh.SHFreeSpace` (e.g. {"margin_scale": 1.0,
    "solver": "daqp"}), as a dict or a tuple of (key, value) pairs.
    """

    order: int = knob(4, "", "SH degree L ((L+1)^2 coefficients)")
    region_radius: float | None = knob(
        None, "m", "radius of concern R (None: v_max * horizon + agent radius)"
    )
    eps: float = knob(1e-3, "m", "smoothing length of the constraint's direction")
    fit_options: Any = knob((), "-", "extra SHFreeSpace keyword arguments, e.g. {'solver': 'daqp'}")

    def __post_init__(self) -> None:
        if int(self.order) != self.order or self.order < 0:
            raise ValueError(f"sh.order must be a non-negative integer, got {self.order!r}")
        if self.region_radius is not None and not self.region_radius > 0:
            raise ValueError(f"sh.region_radius must be > 0 m, got {self.region_radius!r}")
        if not (np.isfinite(self.eps) and self.eps > 0):
            raise ValueError(f"sh.eps must be > 0 m, got {self.eps!r}")
        opts = dict(self.fit_options)
        object.__setattr__(self, "fit_options", tuple(sorted(opts.items())))


@dataclass(frozen=True)
class EscapeConfig:
    """The escape from an INFEASIBLE fit (a section of `SHMPCConfig`).

    When the fit reports INFEASIBLE (the centre is already within the eroded radius of a
    measured point, so no region exists), skip the MPC and fly at `speed` (m/s) along the
    measured direction that moves away from every intruding point and has the largest free
    distance once they are ignored (`SHFreeSpace.escape_direction`), among those that leave
    room to stop inside the bounds when respect_bounds; stop if there is none (with
    moving.speed > 0, where stopping is not safe, take the best direction out of the bounds
    first: `escape_leaves_bounds` in the record). enabled=False: stop.
    """

    enabled: bool = knob(True, "-", "back out of an INFEASIBLE fit (else stop)")
    speed: float = knob(0.3, "m/s", "escape speed (plus moving.speed)")

    def __post_init__(self) -> None:
        if not (np.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"escape.speed must be > 0 m/s, got {self.speed!r}")


@dataclass(frozen=True)
class MovingObstacleConfig:
    """Margins for moving obstacles (a section of `SHMPCConfig`; a margin, not a prediction).

    speed (m/s): an assumed bound on how fast obstacles move (0, the default, is the
    paper's static world). When > 0: (1) the erosion grows by speed * lead_time (s), so
    every planned position keeps that much more clearance from every measured point; (2) a
    plan sample t s ahead must keep speed * min(t, growth_horizon) (s) more radial margin
    inside the region (`SHConstraint`'s growth); (3) the escape flies at escape.speed +
    speed. Replanning every step keeps all of it current (no velocities are estimated).
    """

    speed: float = knob(0.0, "m/s", "assumed bound on obstacle speed (0: static world)")
    lead_time: float = knob(0.25, "s", "extra erosion = speed x lead_time")
    growth_horizon: float = knob(0.5, "s", "sample t s ahead keeps speed x min(t, this) more")

    def __post_init__(self) -> None:
        if not (np.isfinite(self.speed) and self.speed >= 0):
            raise ValueError(f"moving.speed must be >= 0 m/s, got {self.speed!r}")
        for name in ("lead_time", "growth_horizon"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"moving.{name} must be >= 0 s, got {value!r}")

    @property
    def margin(self) -> float:
        """Extra erosion (m) for obstacles moving up to `speed`: speed x lead time."""
        return self.speed * self.lead_time


@dataclass(frozen=True)
class SHMPCConfig(MPCPlannerConfig):
    """SH-MPC settings: the common MPC sections (`MPCPlannerConfig`) plus `sh` (the fit and
    constraint), `escape` and `moving` (moving-obstacle margins).

    margins.safety (m) is added to the agent radius for the fit's erosion (the constraint
    is tight at the optimum; without it the drone grazes walls and the next scan reads as
    an intrusion); margins.constraint (m): plans keep this far inside the region's
    boundary (a centre exactly on the eroded boundary makes the next region collapse along
    the wall). local_goal: when the goal lies outside the fitted region, turn it (same
    distance) towards the ray whose eroded free point (free distance x local_goal.scale)
    comes nearest the goal: the raw rays see a gap the order-L region smooths over (a
    departure from the paper's plain cost that avoids stalling in front of walls).
    """

    sh: SHConfig = section(SHConfig, "SH free-space fit and constraint")
    escape: EscapeConfig = section(EscapeConfig, "escape from an INFEASIBLE fit")
    moving: MovingObstacleConfig = section(MovingObstacleConfig, "moving-obstacle margins")
    tracks: TrackerConfig = section(TrackerConfig, "lidar tracks and their predicted clearance")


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
        radius = config.sh.region_radius
        if radius is None:
            radius = radius_of_concern(v_max, config.horizon, r_agent)
        self.free_space = SHFreeSpace(
            order=config.sh.order,
            radius=radius,
            agent_radius=r_agent + config.margins.safety + config.moving.margin,
            **dict(config.sh.fit_options),
        )
        self.sh_part = SHRegionPart(self.free_space, interface.lidar.directions)
        self.sh_constraint = SHConstraint(
            config.sh.order,
            eps=config.sh.eps,
            shrink=config.margins.constraint,
            growth=config.moving.speed,
            growth_horizon=config.moving.growth_horizon,
            part=self.sh_part.name,
        )
        factories = [self.sh_constraint]
        parts = [self.sh_part]
        # Moving obstacles from tracks (issue 17): a perception part and a time-indexed
        # clearance constraint per moving track; the SH region stays the static one.
        self.track_part, self.track_constraint = None, None
        if config.tracks.enabled:
            tc = config.tracks
            self.track_part = TrackerPart(tc) if tc.source == "lidar" else TruthTracksPart()
            self.track_constraint = TrackConstraint(
                tc.slots,
                r_agent,
                margin=tc.margin,
                kappa=tc.kappa,
                part=self.track_part.name,
                relax=tc.relax,
            )
            factories.append(self.track_constraint)
            parts.append(self.track_part)
        self.bounds = BoundsConstraint(config.margins.bounds) if config.respect_bounds else None
        if self.bounds is not None:
            factories.append(self.bounds)
        super().__init__(interface, config, factories, interface_provider, parts)

    def _moving_tracks(self, ctx) -> list:
        """The moving tracks the constraint holds this step (nearest first), or []."""
        if self.track_part is None:
            return []
        return ctx.parts[self.track_part.name].moving(ctx.x0[0:3], self.track_constraint.slots)

    def _escape_speed(self, tracks) -> float:
        """escape.speed + moving.speed, plus the fastest moving track's speed (m/s)."""
        fastest = max((float(np.linalg.norm(t.velocity[0:2])) for t in tracks), default=0.0)
        return self.config.escape.speed + self.config.moving.speed + fastest

    def _escape(self, ctx, rec):
        from planners.sh import FitStatus

        region = ctx.parts[self.sh_part.name]
        if region.status is not FitStatus.INFEASIBLE:
            return None
        rec.info["escape_direction"] = None
        if not self.config.escape.enabled or region.scan is None:
            return np.zeros(3)
        tracks = self._moving_tracks(ctx)
        speed = self._escape_speed(tracks)
        limit = None
        if self.bounds is not None:
            # Never escape out of the flight bounds: a direction must leave room to stop
            # (the closed loop's first-order lag runs on about speed x tau).
            lo, hi = self.bounds.box(self.interface)
            room = box_exit_distance(ctx.x0[:3], region.scan.directions, lo, hi)
            limit = room - speed * float(self.interface.closed_loop.tau)
        if tracks:
            # Predictions: only directions still clear of the moving tracks' predicted
            # shapes over the escape window (or the least bad ones) qualify.
            dirs = region.scan.directions
            scores = predicted_scores(self.track_constraint, tracks, ctx.x0[:3], dirs, speed)
            keep = np.where(qualified(scores), np.inf, 0.0)
            limit = keep if limit is None else np.minimum(limit, keep)
        direction, free = self.free_space.escape_direction(region.scan, limit)
        rec.info["escape_leaves_bounds"] = False
        if direction is None and limit is not None and (self.config.moving.speed > 0 or tracks):
            # Cornered against the bounds: stopping is safe only if nothing moves, so with
            # moving obstacles assumed, crossing the (virtual) bounds beats being hit.
            direction, free = self.free_space.escape_direction(region.scan)
            rec.info["escape_leaves_bounds"] = direction is not None
        if direction is None:
            return np.zeros(3)
        rec.info["escape_direction"] = direction.tolist()
        rec.info["escape_free"] = free
        return speed * direction

    def _fresh_factories(self) -> tuple[str, ...]:
        """The track constraint while a moving track is held: a fallback plan's clearance
        from moving tracks is checked against this step's predictions (the static SH
        region it was planned in still vouches for the static part)."""
        ctx = self.last_percept
        if self.track_constraint is None or ctx is None or not self._moving_tracks(ctx):
            return ()
        return (self.track_constraint.name,)

    def _fallback(self, mem, x0, p, t_now, rec):
        """The shared fallback (plan tail, else stop); with moving tracks near and braking
        now not checked safe against this step's constraints (their predictions included),
        a stop is not safe, so it becomes an escape along the direction whose predicted
        clearance from them stays best (with free static space and room in the bounds)."""
        u = super()._fallback(mem, x0, p, t_now, rec)
        ctx = self.last_percept
        if rec.fallback != Fallback.STOP.value or ctx is None or not self.config.escape.enabled:
            return u
        if rec.info.get("fallback_checked") != "none":
            return u  # braking now is checked against this step's predictions: keep it
        tracks = self._moving_tracks(ctx)
        region = ctx.parts[self.sh_part.name]
        if not tracks or region.scan is None or region.scan.directions.shape[0] == 0:
            return u
        speed = self._escape_speed(tracks)
        dirs = region.scan.directions
        scores = predicted_scores(self.track_constraint, tracks, x0[:3], dirs, speed)
        room = None
        if self.bounds is not None:
            lo, hi = self.bounds.box(self.interface)
            room = box_exit_distance(x0[:3], dirs, lo, hi) - speed * float(
                self.interface.closed_loop.tau
            )
        # room to fly one decision period at this speed and then brake (the closed loop's
        # first-order lag runs on about speed x tau) inside the eroded free distance
        tau = float(self.interface.closed_loop.tau)
        stop = max(0.3, speed * (tau + float(self.interface.decision_dt)))
        # and a direction whose predicted flight from the current state (its velocity
        # included), one period out and then braking, stays in the static free space: in
        # Rooms a phantom track's escape otherwise slid the drone into a wall
        model = transition(
            float(self.interface.closed_loop.k), tau, float(self.interface.decision_dt)
        )
        direction = static_safe_direction(
            scores, dirs, region.scan.free, room, stop, x0, speed, model
        )
        if direction is None:
            return u
        rec.fallback, rec.plan = Fallback.ESCAPE.value, None
        rec.info["escape_direction"] = direction.tolist()
        rec.info["escape_reason"] = "tracks"
        return speed * direction

    def _local_goal(self, ctx, rec=None):
        """With the guide (guide.enabled): the farthest guide-path point inside the SH region
        (`planners.guide.guided_local_goal`). Otherwise, or when no path point is inside: the
        shared lidar local-goal rule (`planners.mpc.local_goal`) on the fit's own erosion
        (`region.scan`, no second pass over the rays), with the region's radius as the free
        distance towards the goal."""
        region = ctx.parts[self.sh_part.name]
        free = region.scan
        if not self.config.local_goal.enabled or free is None or free.directions.shape[0] == 0:
            return ctx.goal
        p0 = np.asarray(ctx.x0[:3], dtype=float)
        step = ctx.parts.get("guide")
        if step is not None and region.ok:
            margin = self.config.margins.constraint
            lg = guide_goal(step, p0, ctx.goal, region.radius, margin, self.config.guide, rec)
            if lg is not None:
                return lg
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
            scale=self.config.local_goal.scale,
            margin=self.config.margins.constraint,
            goal_free=r_goal,
        )

    @property
    def last_region(self):
        """The latest step's `SHRegion` (from `last_percept`), or None before the first."""
        return None if self.last_percept is None else self.last_percept.parts[self.sh_part.name]


def make_sh_mpc(env: Any, config: SHMPCConfig | None = None) -> SHMPCPlanner:
    """Factory registered as "sh-mpc": reads `env.unwrapped.planner_interface()` only (again
    before every step: the bounds can change between episodes). Works on a fresh env.
    `planners.make("sh-mpc", env, **overrides)` builds `config` from dotted overrides."""
    unwrapped = env.unwrapped
    return SHMPCPlanner(unwrapped.planner_interface(), config, unwrapped.planner_interface)
