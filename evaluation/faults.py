"""Faults injected mid-flight, in the simulator, for the safety stress tests and soak.

`FaultyPlanner` wraps an MPC planner (`planners.mpc.planner.RecedingHorizonPlanner`)
and switches a fault on during the episode, at a step drawn per episode from its own
seeded generator, once the drone is near obstacles (and, for the solver fault, moving):

- `FaultKind.SOLVER_OFF`: from then on every solve fails without running (the primary
  solver, its cold retry and Ipopt all "disabled"); the planner's fallback must bring
  the drone to rest without a collision.
- `FaultKind.LIDAR`: from then on the ranges the planner sees get 10 cm Gaussian noise on
  hits, 30 % dropout (a dropped ray reads max range: "free") and NaN bursts (on a
  random 20 % of steps, 30 % of the rays read NaN), via `sh_gym.wrappers.corrupt_ranges`.

The trigger: the step at which the nearest lidar hit inside a cone of half-angle
`ahead_deg` around the velocity (hits ahead of the drone; floor hits, world z < 5 cm,
do not count) is within `near_m` (m) and the speed is at least `min_speed` (m/s), plus
a random delay of 0 to `max_delay` steps; the flight before it is clean. The lidar's
rays are in the body frame; the cone is taken in the world-aligned frame, from the
observation's attitude. The env, its physics and its own lidar noise are untouched,
so collisions are the true geometry's.

Randomness: `numpy.random.default_rng([fault seed, episode seed])`; the rollout hands
the episode seed over through `seed_episode(seed)` (`evaluation.rollout`), so an episode
and its faults replay exactly. The step records pass through, with
`info["fault_active"]` added.

    register_faulty("sh-mpc", FaultSpec(FaultKind.SOLVER_OFF))  # -> "sh-mpc+solver-off"
    run_episode("Forest", "sh-mpc+solver-off", seed=3)
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

import numpy as np

FLOOR_Z = 0.05  # m: hits below this height are the floor, not an obstacle ahead


class FaultKind(str, enum.Enum):
    """Which fault switches on mid-flight (see the module docstring)."""

    SOLVER_OFF = "solver-off"
    LIDAR = "lidar"


@dataclass(frozen=True)
class FaultSpec:
    """A mid-flight fault. near_m (m), min_speed (m/s), ahead_deg (deg): the trigger;
    max_delay (steps): random delay after it; noise_std (m), dropout, burst_probability (per step),
    burst_nan_fraction: the lidar fault's parameters; seed: the fault generator's seed."""

    kind: FaultKind = FaultKind.SOLVER_OFF
    near_m: float = 2.0
    min_speed: float = 1.0
    ahead_deg: float = 30.0
    max_delay: int = 3
    noise_std: float = 0.10
    dropout: float = 0.30
    burst_probability: float = 0.2
    burst_nan_fraction: float = 0.3
    seed: int = 0

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", FaultKind(self.kind))
        except ValueError:
            names = [k.value for k in FaultKind]
            raise ValueError(f"kind must be one of {names}, got {self.kind!r}") from None
        if not (self.near_m > 0 and self.min_speed >= 0):
            raise ValueError(f"need near_m > 0 m and min_speed >= 0 m/s, got {self}")
        if int(self.max_delay) != self.max_delay or self.max_delay < 0:
            raise ValueError(f"max_delay must be an integer >= 0, got {self.max_delay!r}")
        for name in ("dropout", "burst_probability", "burst_nan_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")

    @property
    def suffix(self) -> str:
        return self.kind.value


class FaultyPlanner:
    """An MPC planner with a fault switched on mid-flight (see the module docstring)."""

    def __init__(self, inner: Any, spec: FaultSpec, lidar: Any) -> None:
        self.inner = inner
        self.spec = spec
        self.directions = np.asarray(lidar.directions, dtype=float)
        self.max_range = float(lidar.max_range)
        self.min_range = float(lidar.min_range)
        self._solve = inner.solver.solve
        self.seed_episode(0)

    # The rollout's hook: the episode seed, after reset().
    def seed_episode(self, seed: int) -> None:
        self.rng = np.random.default_rng([int(self.spec.seed), int(seed)])
        self.delay = int(self.rng.integers(0, self.spec.max_delay + 1))
        self.armed_at: int | None = None
        self.active_from: int | None = None
        self.step = 0
        self.inner.solver.solve = self._solve

    def reset(self) -> None:
        self.inner.reset()
        self.seed_episode(0)

    @property
    def last_record(self):
        return self.inner.last_record

    @property
    def records(self):
        return self.inner.records

    def close(self) -> None:
        close = getattr(self.inner, "close", None)
        if callable(close):
            close()

    def _triggered(self, obs: dict) -> bool:
        if self.active_from is not None:
            return True
        from sh_gym.contract import QUAT, VEL, quat_to_matrix

        s = np.asarray(obs["state"], dtype=float)
        vel = s[VEL]
        speed = float(np.linalg.norm(vel))
        ranges = np.asarray(obs["lidar"], dtype=float)
        near = False
        if speed > 1e-6:
            world = self.directions @ quat_to_matrix(s[QUAT]).T
            ahead = world @ (vel / speed) >= np.cos(np.radians(self.spec.ahead_deg))
            above_floor = s[2] + ranges * world[:, 2] > FLOOR_Z
            hits = ranges[ahead & above_floor & (ranges < self.max_range * (1 - 1e-6))]
            near = hits.size > 0 and float(hits.min()) <= self.spec.near_m
        if self.armed_at is None and near and speed >= self.spec.min_speed:
            self.armed_at = self.step
        if self.armed_at is not None and self.step >= self.armed_at + self.delay:
            self.active_from = self.step
            if self.spec.kind is FaultKind.SOLVER_OFF:
                self.inner.solver.solve = _disabled_solve
        return self.active_from is not None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        active = self._triggered(observation)
        obs = observation
        if active and self.spec.kind is FaultKind.LIDAR:
            from sh_gym.wrappers import corrupt_ranges

            burst = self.rng.random() < self.spec.burst_probability
            ranges = corrupt_ranges(
                np.asarray(observation["lidar"]),
                self.rng,
                self.max_range,
                self.min_range,
                noise_std=self.spec.noise_std,
                dropout=self.spec.dropout,
                nan_fraction=self.spec.burst_nan_fraction if burst else 0.0,
            )
            obs = dict(observation, lidar=ranges)
        out = self.inner.predict(obs, state, episode_start, deterministic)
        rec = self.inner.last_record
        if rec is not None:
            rec.info["fault_active"] = bool(active)
        self.step += 1
        return out


def _disabled_solve(p, w0, lam_x0=None, lam_g0=None, reduced=False):
    """`MPCSolver.solve` with no solver: one failed attempt, on the full or reduced problem."""
    from planners.mpc.solvers import SolveResult

    w = np.asarray(w0, dtype=float)
    return [SolveResult(w, None, None, "disabled (fault injection)", False, 0, np.inf, "off", 0.0)]


def faulty_factory(inner_name: str, spec: FaultSpec):
    """A planner factory (env, **config) -> `FaultyPlanner` around `planners.make(inner_name)`."""

    def make(env: Any, **config: Any) -> FaultyPlanner:
        import planners

        inner = planners.make(inner_name, env, **config)
        return FaultyPlanner(inner, spec, env.unwrapped.planner_interface().lidar)

    return make


def register_faulty(inner_name: str, spec: FaultSpec) -> str:
    """Register "<inner>+<fault>" (once) in the planner registry; returns the name."""
    import planners

    name = f"{inner_name}+{spec.suffix}"
    if spec.seed:
        name += f"-s{spec.seed}"
    if name not in planners.registered():
        planners.register(name, faulty_factory(inner_name, spec))
    return name
