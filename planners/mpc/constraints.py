"""Collision-avoidance constraints as pluggable factories for the one MPC builder.

A `ConstraintFactory` is built into the MPC once (symbolically) and fed numbers
every step:

- `build(positions, times, params)` gets the CasADi positions (3, M) of every
  constrained sample (intermediate points and knots, in time order, world
  frame, metres), their times after the current instant `times` (M,) in
  seconds, and its own symbolic parameter vector `params` (n_parameters, 1).
  It returns a `ConstraintBlock`: expressions g (m, 1) with numeric bounds
  lb <= g <= ub.
- `numeric_parameters(context)` turns the step's perception output (`StepContext`,
  built once per step by `planners.perception.Perception`) into the (n_parameters,)
  float vector for `params`: a pure function of the context, no state kept. The
  expensive per-step work (fitting a region, clustering points) is a perception part
  whose output the factory reads from `context.parts`.
- `describe(context)`: per-step facts for the record, from the same context.
- optional `vacuous(params)`: True when, with its numbers `params` (n_parameters,) of
  this step, every one of its rows is identically satisfied with zero gradient (e.g. the
  moving-track constraint with no moving track held); the planner then solves the
  problem built without this factory (`SolverConfig.drop_vacuous`), the same plan with
  fewer QP rows. A factory without the method is always solved.

The SH star-convex constraint (`planners.mpc.sh_constraint`) and the ellipsoid
baselines are factories; the model, cost, solver and fallback are shared.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from planners.mpc import step_kernels


@dataclass(frozen=True)
class ConstraintBlock:
    """Constraint expressions `expr` (m, 1) CasADi with bounds lb (m,) <= expr <= ub (m,).

    Use +-np.inf for one-sided bounds.
    """

    expr: Any
    lb: np.ndarray
    ub: np.ndarray

    def __post_init__(self) -> None:
        m = int(self.expr.shape[0]) if self.expr.shape[1] == 1 else -1
        lb = np.asarray(self.lb, dtype=float).reshape(-1)
        ub = np.asarray(self.ub, dtype=float).reshape(-1)
        if m < 0 or lb.shape != (m,) or ub.shape != (m,):
            raise ValueError(
                f"ConstraintBlock needs a column expr and bounds of its length; got expr "
                f"{self.expr.shape}, lb {lb.shape}, ub {ub.shape}"
            )
        if np.any(lb > ub):
            raise ValueError("ConstraintBlock has lb > ub")
        object.__setattr__(self, "lb", lb)
        object.__setattr__(self, "ub", ub)


@dataclass(frozen=True)
class StepContext:
    """What a constraint factory may read each decision step (plain data).

    x0: (6,) state [p, v] at measurement time, world frame (m, m/s).
    goal: (3,) goal position, world frame (m).
    points: (n, 3) lidar points, origin at the drone, world-aligned axes (m);
        no-hit rays sit at the lidar's max range (see `hits`).
    hits: (n,) bool, True where the ray hit something.
    interface: the env's `sh_gym.contract.PlannerInterface` (obstacles for oracles).
    previous_positions: (M, 3) world positions of the last feasible plan's samples,
        shifted to start now (for linearising constraints), or None. Computed only for
        planners with a factory or perception part that declares the class attribute
        `reads_previous_positions = True` (else None: nothing would read it).
    time: seconds since episode start.
    ranges: (n,) lidar ranges (m) along `interface.lidar.directions` (body frame), or None.
    rotation: (3, 3) body -> world rotation at measurement time, or None; with `ranges`
        it lets a factory work in the lidar's fixed body-frame pattern
        (`points == (ranges[:, None] * directions) @ rotation.T`).
    n_unknown_rays: rays with a non-finite or negative range (unknown, see
        `sh_gym.contract.ray_known`).
    parts: the perception parts' outputs by part name (e.g. "sh": the `SHRegion`,
        "ellipsoids": the inflated ellipsoids, "scan_free": (directions, free distances),
        "tracks": a `planners.perception.tracks.TrackSet`),
        filled once per step by `planners.perception.Perception.perceive`.
    """

    x0: np.ndarray
    goal: np.ndarray
    points: np.ndarray
    hits: np.ndarray
    interface: Any
    previous_positions: np.ndarray | None = None
    time: float = 0.0
    ranges: np.ndarray | None = None
    rotation: np.ndarray | None = None
    n_unknown_rays: int = 0
    parts: dict = field(default_factory=dict)


@runtime_checkable
class ConstraintFactory(Protocol):
    """A collision-avoidance constraint family; see the module docstring."""

    name: str
    n_parameters: int

    def build(self, positions: Any, times: np.ndarray, params: Any) -> ConstraintBlock: ...

    def numeric_parameters(self, context: StepContext) -> np.ndarray: ...

    def describe(self, context: StepContext) -> dict:
        """Per-step facts for the planner's record (status flags etc.); may be empty."""
        ...


class BallConstraint:
    """Stay inside a ball: |p - c| <= R, with c (3) and R as parameters.

    A minimal reference factory (used in tests and as a template); the ball's
    centre and radius come from `centre_radius(context)`.
    """

    name = "ball"
    n_parameters = 4

    def __init__(self, centre_radius) -> None:
        self._centre_radius = centre_radius

    def build(self, positions, times, params) -> ConstraintBlock:
        c, r = params[0:3], params[3]
        d = positions - ca.repmat(c, 1, positions.shape[1])
        g = (ca.sum1(d * d) - r**2).T
        m = positions.shape[1]
        return ConstraintBlock(g, np.full(m, -np.inf), np.zeros(m))

    def numeric_parameters(self, context: StepContext) -> np.ndarray:
        c, r = self._centre_radius(context)
        return np.concatenate([np.asarray(c, dtype=float).reshape(3), [float(r)]])

    def describe(self, context: StepContext) -> dict:
        return {}


class BoundsConstraint:
    """Keep every sample inside the env's box bounds shrunk by the agent radius.

    lo + r <= p <= hi - r per axis, with lo, hi, r read each step from the
    `PlannerInterface` (bounds_min, bounds_max, agent_radius) as parameters, so a
    scenario that changes its bounds per episode needs no rebuild. Linear.
    `margin` (m) adds clearance beyond the agent radius.
    """

    name = "bounds"
    n_parameters = 6

    def __init__(self, margin: float = 0.0) -> None:
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be >= 0 m, got {margin!r}")
        self.margin = float(margin)

    def build(self, positions, times, params) -> ConstraintBlock:
        m = positions.shape[1]
        lo, hi = params[0:3], params[3:6]
        below = ca.reshape(positions - ca.repmat(lo, 1, m), 3 * m, 1)
        above = ca.reshape(ca.repmat(hi, 1, m) - positions, 3 * m, 1)
        g = ca.vertcat(below, above)
        return ConstraintBlock(g, np.zeros(6 * m), np.full(6 * m, np.inf))

    def box(self, interface: Any) -> tuple[np.ndarray, np.ndarray]:
        """The box (lo, hi) (m, world frame) that the agent's centre must stay in."""
        pad = float(interface.agent_radius) + self.margin
        lo = np.asarray(interface.bounds_min, dtype=float) + pad
        hi = np.asarray(interface.bounds_max, dtype=float) - pad
        return lo, hi

    def numeric_parameters(self, context: StepContext) -> np.ndarray:
        return np.concatenate(self.box(context.interface))

    def describe(self, context: StepContext) -> dict:
        return {}


def box_exit_distance(
    position: np.ndarray, directions: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """How far (m) from ``position`` each unit direction ``(n, 3)`` runs before it leaves the
    box ``[lo, hi]``; 0 for a direction that moves further out of a side the position is
    already beyond. Runs the numba loop of `planners.mpc.step_kernels` where it is
    available (the same numbers)."""
    if step_kernels.available():
        return step_kernels.box_exit_kernel(position, directions, lo, hi)
    p = np.asarray(position, dtype=float)[None, :]
    u = np.asarray(directions, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(u > 0, (hi - p) / u, np.where(u < 0, (lo - p) / u, np.inf))
    return np.maximum(t.min(axis=1), 0.0)
