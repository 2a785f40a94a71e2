"""`Perception`: the parts run once per step, and the `Percept` they fill (see the package)."""

from __future__ import annotations

from collections.abc import Sequence
from time import perf_counter
from typing import Any, Protocol, runtime_checkable

import numpy as np

from planners.mpc.constraints import StepContext
from sh_gym.contract import POS, QUAT, VEL, quat_to_matrix, ray_known

Percept = StepContext  # the one output object of perception (alias, for readers)


@runtime_checkable
class PerceptionPart(Protocol):
    """One box of the perception stage: `name`, `reset()`, `__call__(percept) -> output`.

    A part may read `percept.parts` of the parts before it; its output is stored under
    `percept.parts[name]`. Any per-episode memory lives in the part and `reset()` clears it.
    """

    name: str

    def reset(self) -> None: ...

    def __call__(self, percept: StepContext) -> Any: ...


def perceive_scan(obs: dict, interface: Any) -> dict[str, Any]:
    """State, goal and the world-aligned lidar cloud of one observation (plain arrays).

    Returns the keyword fields of a `StepContext`: x0 (6,) [p (m), v (m/s)] world; goal
    (3,) world (m); points (n, 3) m, drone-centred, world-aligned (unknown rays keep their
    non-finite value); hits (n,) bool (known and short of max range); ranges (n,) m along
    the body-frame pattern; rotation (3, 3) body -> world.
    """
    s = np.asarray(obs["state"], dtype=float)
    x0 = np.concatenate([s[POS], s[VEL]])
    goal = np.asarray(obs["goal"], dtype=float) + x0[:3]
    lidar = interface.lidar
    ranges = np.asarray(obs["lidar"], dtype=float)
    rot = quat_to_matrix(s[QUAT])
    points = (ranges[:, None] * lidar.directions) @ rot.T  # = lidar_points(world-aligned)
    hits = ray_known(ranges) & (ranges < lidar.max_range * (1.0 - 1e-6))
    return dict(x0=x0, goal=goal, points=points, hits=hits, ranges=ranges, rotation=rot)


class Perception:
    """The perception stage: runs its parts in order, once per `perceive` call.

    parts: `PerceptionPart`s; names must be distinct. `calls` counts `perceive` calls
    since construction (tests use it to check one pass per step). `last_part_ms`: the
    latest pass's wall-clock time per part (ms), by part name.
    """

    def __init__(self, parts: Sequence[PerceptionPart] = ()) -> None:
        names = [p.name for p in parts]
        if len(set(names)) != len(names):
            raise ValueError(f"perception part names must be distinct, got {names}")
        self.parts = tuple(parts)
        self.calls = 0
        self.last_part_ms: dict[str, float] = {}

    def reset(self) -> None:
        """Clear every part's per-episode state (call at episode start)."""
        for part in self.parts:
            part.reset()

    def perceive(
        self,
        obs: dict,
        interface: Any,
        previous_positions: np.ndarray | None = None,
        time: float = 0.0,
    ) -> StepContext:
        """The step's `Percept`: scan fields, then every part's output in `parts`."""
        self.calls += 1
        scan = perceive_scan(obs, interface)
        n_unknown = int(np.count_nonzero(~ray_known(scan["ranges"])))
        percept = StepContext(
            interface=interface,
            previous_positions=previous_positions,
            time=time,
            n_unknown_rays=n_unknown,
            parts={},
            **scan,
        )
        times = {}
        for part in self.parts:
            t0 = perf_counter()
            percept.parts[part.name] = part(percept)
            times[part.name] = 1e3 * (perf_counter() - t0)
        self.last_part_ms = times
        return percept

    def part(self, name: str) -> PerceptionPart:
        """The part called `name`; `KeyError` listing the names if there is none."""
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(f"no perception part {name!r}; parts: {[p.name for p in self.parts]}")
