"""Ellipsoid and free-distance perception parts (the ellipsoid baselines' perception).

- `EllipsoidPart` ("ellipsoids"): the step's inflated obstacle ellipsoids, nearest first,
  from the env's obstacle list (oracle) or from clusters of the lidar cloud
  (`planners.ellipsoid.sources.EllipsoidSource`); world frame, m.
- `ScanFreePart` ("scan_free"): (world-aligned unit directions (n, 3), free distances (n,)
  m) of the scan after geometric erosion (`planners.mpc.local_goal.ScanFreeDistances`),
  for the local goal. Unknown (non-finite) rays get free distance 0.
"""

from __future__ import annotations

from typing import Any

from planners.mpc.constraints import StepContext


class EllipsoidPart:
    """Perception part "ellipsoids": `source.ellipsoids(percept, clearance)` once per step
    (inflated by the agent radius plus `clearance`, m)."""

    def __init__(self, source: Any, name: str = "ellipsoids", clearance: float = 0.0) -> None:
        self.name = name
        self.source = source
        self.clearance = float(clearance)

    def reset(self) -> None:
        """No per-episode state."""

    def __call__(self, percept: StepContext) -> list:
        return self.source.ellipsoids(percept, self.clearance)


class ScanFreePart:
    """Perception part "scan_free": eroded free distances along the body-frame pattern."""

    def __init__(self, scan_free: Any, name: str = "scan_free") -> None:
        self.name = name
        self.scan_free = scan_free

    def reset(self) -> None:
        """No per-episode state."""

    def __call__(self, percept: StepContext):
        if percept.ranges is None:
            return None
        return self.scan_free(percept.ranges, percept.rotation)
