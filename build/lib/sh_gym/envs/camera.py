"""Camera placement for the env's rgb_array frames (metres, degrees; world frame, z up)."""

from __future__ import annotations

import math

import numpy as np

from sh_gym.envs.config import CameraView
from sh_gym.scenarios.types import ScenarioSpec

CHASE_FOV = 60.0  # deg, vertical field of view of the chase camera
TOP_DOWN_FOV = 12.0  # deg: narrow, from far away, so the view is nearly orthographic
CHASE_BACK = 1.6  # m behind the drone
CHASE_UP = 0.7  # m above it
CHASE_LOOK_AHEAD = 1.0  # m ahead of the drone is the view's target


def camera_fov(view: CameraView) -> float:
    """Vertical field of view (deg) of a view."""
    return TOP_DOWN_FOV if view is CameraView.TOP_DOWN else CHASE_FOV


def camera_pose(
    view: CameraView,
    scenario: ScenarioSpec,
    position: np.ndarray,
    yaw: float,
    render_size: tuple[int, int],
) -> tuple[tuple, tuple, tuple]:
    """(eye, target, up) for the chase view (behind the drone along its heading `yaw`, rad)
    or the top-down view (the scenario's whole bounds, x to the right, y up)."""
    if view is CameraView.TOP_DOWN:
        lo, hi = np.asarray(scenario.bounds_min), np.asarray(scenario.bounds_max)
        cx, cy = 0.5 * (lo[:2] + hi[:2])
        w, h = render_size
        half = 0.5 * max((hi[0] - lo[0]) / (w / h), hi[1] - lo[1])
        height = 1.05 * half / math.tan(math.radians(0.5 * TOP_DOWN_FOV)) + hi[2]
        return (cx, cy, height), (cx, cy, 0.0), (0.0, 1.0, 0.0)
    p = position
    c, s = math.cos(yaw), math.sin(yaw)
    eye = (p[0] - CHASE_BACK * c, p[1] - CHASE_BACK * s, p[2] + CHASE_UP)
    target = (p[0] + CHASE_LOOK_AHEAD * c, p[1] + CHASE_LOOK_AHEAD * s, p[2])
    return eye, target, (0.0, 0.0, 1.0)
