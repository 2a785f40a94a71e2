"""Configuration types of the drone navigation env: action type, reward weights, camera."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


class ActionType(str, enum.Enum):
    """What the env's `Box(-1, 1, (4,))` action means.

    VELOCITY: world-frame velocity command (x `v_max`, m/s) and yaw-rate command
        (x `yaw_rate_max`, rad/s), tracked by the cascaded controller. The default;
        what the planners use.
    THRUST_RATES: normalised collective thrust and body rates, for RL research:
        thrust = m g (1 + a[0]) (so a[0] = 0 hovers and a[0] = -1 is zero thrust),
        body rates = a[1:4] x `ControllerGains.max_rate` (rad/s), tracked by the
        body-rate loop only.
    """

    VELOCITY = "velocity"
    THRUST_RATES = "thrust_rates"


class CameraView(str, enum.Enum):
    """rgb_array camera: behind and above the drone, or looking down on the whole scenario."""

    CHASE = "chase"
    TOP_DOWN = "top_down"


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the named reward terms (each reported in `info` as `reward_<name>`).

    Attributes:
        progress: reward per metre of decrease of the distance to the goal (1/m).
        collision: penalty (subtracted) when the drone touches an obstacle or the floor.
        control: weight of the control-effort penalty -control * mean(action^2).
        success: bonus when the goal is reached.
        out_of_bounds: penalty (subtracted) when the drone's centre leaves the scenario's
            bounds without a collision in the same step; None (the default) means the
            same as `collision`, so flying out of the volume is no cheaper than crashing.
    """

    progress: float = 1.0
    collision: float = 10.0
    control: float = 0.01
    success: float = 10.0
    out_of_bounds: float | None = None

    def __post_init__(self) -> None:
        if self.out_of_bounds is None:
            object.__setattr__(self, "out_of_bounds", self.collision)
        for name in ("progress", "collision", "control", "success", "out_of_bounds"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"RewardConfig.{name} must be a finite number >= 0, got {v!r}")

    def terms(self, progress, collided, out_of_bounds, success, effort) -> dict:
        """The named reward terms (`reward_<name>`), for one env (scalars) or N (arrays).

        progress: decrease of the distance to the goal (m); collided, out_of_bounds,
        success: bools; effort: mean(action^2). Both simulation backends call this, and
        the reward is the sum of the terms in this order.
        """
        oob_only = np.logical_and(out_of_bounds, np.logical_not(collided))
        return {
            "reward_progress": self.progress * progress,
            "reward_collision": np.where(collided, -self.collision, 0.0),
            "reward_out_of_bounds": np.where(oob_only, -self.out_of_bounds, 0.0),
            "reward_control": -self.control * effort,
            "reward_success": np.where(success, self.success, 0.0),
        }
