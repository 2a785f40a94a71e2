"""`ShieldConfig`: the SH safety shield's settings (a nested frozen dataclass).

The SH fit, the margins and the escape are the very sections SH-MPC uses
(`planners.sh_mpc.SHConfig`, `planners.mpc.planner.MarginsConfig`,
`planners.sh_mpc.EscapeConfig`), with the same defaults, so the shield constrains the
policy with the region SH-MPC would plan in. `planners.describe("ppo+shield")` lists
every knob with unit, default and doc.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.config import knob, section
from planners.mpc.planner import MarginsConfig
from planners.mpc.problem import TerminalCondition
from planners.sh_mpc import EscapeConfig, SHConfig


class ShieldError(ValueError):
    """A bad argument to the shield: the message names the field and its valid values."""


@dataclass(frozen=True)
class ShieldConfig:
    """Settings of `planners.shield.SHShield`.

    hold: how long (s) the shield predicts the command is held before braking (None: the
    env's decision step, the time the command is actually held). n_intermediate: constrained
    samples strictly inside the hold (the hold's end is always one). brake_samples:
    constrained samples on the braking segment after the hold (evenly spaced along it, its
    end at rest included). terminal: "brake" (the shielded motion continues with input 0 to
    rest, and that segment is constrained: SH-MPC's guarantee) or "none" (only the hold is
    checked: no guarantee that the drone can still stop; for ablations only).
    fit_horizon (s): the SH region's radius of concern is v_max * fit_horizon + agent radius
    when sh.region_radius is None (2 s: SH-MPC's default horizon, so the same region).
    accel_scale: share of the controller's tilt-limited acceleration the shielded command
    and the braking may ask of the model (None, the default: not constrained, so a command
    is changed only for the free space). respect_bounds: keep every sample inside the env's
    bounds (less agent radius and margins.bounds). max_iterations: SQP iterations of the
    projection. backoff (m): the linearised QP aims this far inside each constraint, so
    that its iterate is feasible for the exact (nonlinear) check that accepts it.
    keep_records: keep at most this many step records (oldest dropped).
    """

    hold: float | None = knob(None, "s", "predicted hold of the command (None: decision dt)")
    n_intermediate: int = knob(3, "", "constrained samples strictly inside the hold")
    brake_samples: int = knob(4, "", "constrained samples on the braking segment")
    terminal: TerminalCondition = knob(
        TerminalCondition.BRAKE, "-", "'brake' (checked braking to rest) or 'none' (unsafe)"
    )
    fit_horizon: float = knob(2.0, "s", "radius of concern = v_max x this + agent radius")
    accel_scale: float | None = knob(
        None, "-", "share of the tilt-limited acceleration (None: off)"
    )
    respect_bounds: bool = knob(True, "-", "keep every sample inside the env's bounds")
    max_iterations: int = knob(10, "", "SQP iterations of the projection")
    backoff: float = knob(1e-3, "m", "the linearised QP aims this far inside each constraint")
    keep_records: int = knob(100_000, "", "keep at most this many step records")
    sh: SHConfig = section(SHConfig, "SH free-space fit and constraint (as SH-MPC)")
    margins: MarginsConfig = section(MarginsConfig, "clearances (as SH-MPC)")
    escape: EscapeConfig = section(EscapeConfig, "escape from an INFEASIBLE fit (as SH-MPC)")

    def __post_init__(self) -> None:
        if self.hold is not None and not (np.isfinite(self.hold) and self.hold > 0):
            raise ShieldError(f"hold must be > 0 s or None, got {self.hold!r}")
        for name, low in (("n_intermediate", 0), ("brake_samples", 1), ("max_iterations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < low:
                raise ShieldError(f"{name} must be an integer >= {low}, got {value!r}")
            object.__setattr__(self, name, int(value))
        if int(self.keep_records) != self.keep_records or self.keep_records < 1:
            raise ShieldError(f"keep_records must be a positive integer, got {self.keep_records!r}")
        allowed = (TerminalCondition.BRAKE, TerminalCondition.NONE)
        try:
            terminal = TerminalCondition(self.terminal)
        except ValueError:
            terminal = None
        if terminal not in allowed:
            names = [t.value for t in allowed]
            raise ShieldError(f"terminal must be one of {names}, got {self.terminal!r}")
        object.__setattr__(self, "terminal", terminal)
        if not (np.isfinite(self.fit_horizon) and self.fit_horizon > 0):
            raise ShieldError(f"fit_horizon must be > 0 s, got {self.fit_horizon!r}")
        if self.accel_scale is not None and not (0 < self.accel_scale <= 1):
            raise ShieldError(f"accel_scale must be in (0, 1] or None, got {self.accel_scale!r}")
        if not (np.isfinite(self.backoff) and self.backoff >= 0):
            raise ShieldError(f"backoff must be >= 0 m, got {self.backoff!r}")
