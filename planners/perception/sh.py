"""SH perception part: the step's spherical-harmonic free-space region (Patrick & Bakolas).

`SHRegionPart(free_space, directions)` fits `planners.sh.SHFreeSpace` to the scan once per
step, in the lidar's fixed body-frame pattern rotated exactly to world-aligned axes
(`SHFreeSpace.fit_directions`), or to the world-aligned cloud when the step has no raw
scan. Its output, `percept.parts["sh"]`, is the `SHRegion` (drone-centred, world-aligned,
m) with its `FitStatus` and its eroded scan (`region.scan`, the free distances the local
goal and the escape use). Unknown (non-finite) rays are dropped by the fit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planners.mpc.constraints import StepContext


class SHRegionPart:
    """Perception part "sh": one `SHFreeSpace` fit per step; `fits` counts them.

    free_space: the configured estimator (its pattern tables prepared here, off the loop).
    directions: (n, 3) the lidar's unit ray directions, body frame.
    """

    def __init__(self, free_space: Any, directions: np.ndarray, name: str = "sh") -> None:
        self.name = name
        self.free_space = free_space
        # prepare's read-only copy: scans on it take the estimator's prepared fast path
        self.directions = self.free_space.prepare(directions)
        self.fits = 0

    def reset(self) -> None:
        """No per-episode state (the pattern tables depend only on the lidar)."""

    def __call__(self, percept: StepContext):
        self.fits += 1
        if percept.ranges is not None and percept.rotation is not None:
            return self.free_space.fit_directions(self.directions, percept.ranges, percept.rotation)
        return self.free_space.fit(percept.points)
