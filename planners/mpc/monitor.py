"""The safety monitor: how far inside the region it was planned in the drone actually flew.

Each step the planner remembers the parameters of the region that certified the
command it sent (the accepted plan's, or the fallback's re-checked region). At the
next step, before planning, the flown position (this step's measured position, world
frame, m) is measured against that region: a factory that can say where its region's
boundary is implements `region_margin(theta, position) -> float` (m, positive inside;
`SHConstraint`: r_SH(u) - |p - p0|, the radial margin inside the eroded star-convex
region). The smallest margin over such factories is the step's `monitor_margin`; a
negative one is a violation (the drone left the free space it was promised: model
error beyond the plan margins, a region that was wrong, or a moving obstacle).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def region_margin(
    factories: Sequence[Any], slices: Sequence[slice], params: np.ndarray, position: np.ndarray
) -> float | None:
    """Smallest `region_margin` (m) over the factories that define one, at `position` (3,)
    world; None if none does. `params` is the MPC parameter vector, `slices` each
    factory's part of it (`MPCProblem.factory_slices`)."""
    margins = []
    params = np.asarray(params, dtype=float)
    for f, sl in zip(factories, slices, strict=True):
        fn = getattr(f, "region_margin", None)
        if callable(fn):
            margins.append(float(fn(params[sl], np.asarray(position, dtype=float))))
    return min(margins) if margins else None
