"""The observation and action spaces of the drone env, shared by both simulation backends.

Layout in `sh_gym.contract`; units m, m/s, rad/s, world frame. Observations are clipped
into these generous bounds.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from sh_gym.contract import STATE_DIM

POS_LIMIT = 1000.0  # m
VEL_LIMIT = 50.0  # m/s
ANG_VEL_LIMIT = 100.0  # rad/s


def state_high() -> np.ndarray:
    """Upper bound (13,) float32 of obs["state"] (the lower bound is its negative)."""
    hi = np.full(STATE_DIM, 0.0, dtype=np.float32)
    hi[0:3], hi[3:6], hi[6:10], hi[10:13] = POS_LIMIT, VEL_LIMIT, 1.0, ANG_VEL_LIMIT
    return hi


def observation_space(n_rays: int, max_range: float) -> spaces.Dict:
    """Dict(state (13,), goal (3,), lidar (n_rays,)) of float32 Boxes."""
    hi = state_high()
    return spaces.Dict(
        {
            "state": spaces.Box(-hi, hi, dtype=np.float32),
            "goal": spaces.Box(-2 * POS_LIMIT, 2 * POS_LIMIT, (3,), dtype=np.float32),
            "lidar": spaces.Box(0.0, float(max_range), (int(n_rays),), dtype=np.float32),
        }
    )


def action_space() -> spaces.Box:
    """Box(-1, 1, (4,), float32); its meaning is `sh_gym.envs.config.ActionType`."""
    return spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
