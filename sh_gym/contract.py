"""The observation contract between the env and the planners, as plain data.

Planners (`planners/`) depend on this module and on numpy arrays only, never on
PyBullet or an env object's internals. Units: metres, seconds, radians.
Frames: world is z up; the body frame is x forward, y left, z up, attached to
the drone's centre of mass.

Observation (a `gymnasium.spaces.Dict` of float32 Boxes):

| key   | shape | meaning                                                     | unit       |
|-------|-------|-------------------------------------------------------------|------------|
| state | (13,) | position (0-2), velocity (3-5), quaternion x,y,z,w (6-9),   | m, m/s, -, |
|       |       | angular velocity (10-12); all in the world frame            | rad/s      |
| goal  | (3,)  | goal position minus drone position, world frame             | m          |
| lidar | (n,)  | range along each fixed body-frame ray; no hit = `max_range` | m          |

Non-finite rays (one meaning, used by every planner): the env itself never returns
one (a ray with no hit within `max_range` reads exactly `max_range`), but a faulty
sensor or a fault-injection wrapper may. A NaN or +/-inf range (or a negative one)
is *unknown*: nothing is known along that ray, so it is neither a hit nor free
space. Free-space models drop it (it bounds nothing and proves nothing free); free
distances along it are 0 m (no motion is justified by it). `ray_known(ranges)` is the
one test for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Named slices into obs["state"]; use these, not literal indices.
POS = slice(0, 3)
VEL = slice(3, 6)
QUAT = slice(6, 10)  # x, y, z, w (PyBullet order)
ANG_VEL = slice(10, 13)
STATE_DIM = 13


@dataclass(frozen=True)
class AccelerationLimits:
    """The acceleration envelope the env's velocity controller can deliver (world frame).

    The controller caps its commanded acceleration a (m/s^2) to
    ``-max_descent_accel <= a_z <= max_climb_accel`` and tilts the thrust axis at most
    `max_tilt` (rad) from vertical, so ``|a_xy| <= (gravity + a_z) * tan(max_tilt)``:
    a second-order cone. Beyond it the first-order model `ClosedLoopModel` predicts
    accelerations the drone does not achieve.
    """

    max_tilt: float
    max_climb_accel: float
    max_descent_accel: float
    gravity: float = 9.81

    def __post_init__(self) -> None:
        if not 0 < self.max_tilt < np.pi / 2:
            raise ValueError(f"max_tilt must be in (0, pi/2) rad, got {self.max_tilt!r}")
        if not (self.max_climb_accel > 0 and 0 < self.max_descent_accel < self.gravity):
            raise ValueError(
                "need max_climb_accel > 0 and 0 < max_descent_accel < gravity (m/s^2), got "
                f"{self.max_climb_accel!r}, {self.max_descent_accel!r}"
            )

    def contains(self, accel: np.ndarray, scale: float = 1.0) -> np.ndarray:
        """Whether each acceleration (..., 3) m/s^2 lies in the envelope shrunk by `scale`."""
        a = np.asarray(accel, dtype=float)
        tan = np.tan(self.max_tilt)
        az_ok = (a[..., 2] <= scale * self.max_climb_accel) & (
            a[..., 2] >= -scale * self.max_descent_accel
        )
        return az_ok & (np.hypot(a[..., 0], a[..., 1]) <= scale * (self.gravity + a[..., 2]) * tan)


@dataclass(frozen=True)
class ClosedLoopModel:
    """Identified response of the env's velocity controller to a velocity command.

    Per world axis: v_dot = (k * u - v) / tau, p_dot = v, with u the commanded
    velocity in m/s (after action scaling). `k` is dimensionless, `tau` in seconds.
    The model holds while that acceleration stays inside `limits` (the controller's
    tilt and climb limits; None: not stated, e.g. a model from elsewhere).
    """

    k: float
    tau: float
    limits: AccelerationLimits | None = None

    def __post_init__(self) -> None:
        if not (self.k > 0 and self.tau > 0):
            raise ValueError(
                f"ClosedLoopModel needs k > 0 and tau > 0, got k={self.k}, tau={self.tau}"
            )


# The env's identified velocity loop (`sh_gym.identify` reproduces it). Stored here,
# in the plain-data contract, so the env needs no import of the identification script.
IDENTIFIED = ClosedLoopModel(k=1.0075, tau=0.4233)


def ray_known(ranges: np.ndarray) -> np.ndarray:
    """Boolean mask of lidar rays whose range (m) is known: finite and >= 0.

    A non-finite (NaN, +/-inf) or negative range is unknown: neither a hit nor free
    (see the module docstring). Shape as `ranges`.
    """
    r = np.asarray(ranges, dtype=float)
    return np.isfinite(r) & (r >= 0.0)


@dataclass(frozen=True)
class ActionScaling:
    """How the velocity action in [-1, 1]^4 maps to commands.

    action[0:3] * v_max -> world-frame velocity command (m/s, per axis);
    action[3] * yaw_rate_max -> yaw-rate command (rad/s).
    """

    v_max: float
    yaw_rate_max: float

    def to_action(self, velocity: np.ndarray, yaw_rate: float = 0.0) -> np.ndarray:
        """Velocity (m/s, world) and yaw rate (rad/s) -> clipped float32 action."""
        a = np.empty(4, dtype=np.float32)
        a[:3] = np.clip(np.asarray(velocity, dtype=float) / self.v_max, -1.0, 1.0)
        a[3] = np.clip(yaw_rate / self.yaw_rate_max, -1.0, 1.0)
        return a


@dataclass(frozen=True)
class LidarSpec:
    """A lidar's fixed ray pattern. `directions` are unit vectors (n, 3) in the body frame."""

    directions: np.ndarray
    max_range: float
    min_range: float = 0.05


@dataclass(frozen=True)
class PlannerInterface:
    """Everything a planner may read from an env, as plain data (no PyBullet).

    Obtain it with `env.unwrapped.planner_interface()`; obstacles are the
    scenario's obstacles at their current poses (for oracle planners).
    """

    lidar: LidarSpec
    agent_radius: float  # m, radius of a ball enclosing the drone's collision shape
    action_scaling: ActionScaling
    closed_loop: ClosedLoopModel
    decision_dt: float  # s, time between actions
    obstacles: tuple  # tuple[sh_gym.scenarios.types.Obstacle, ...], current poses
    goal_tolerance: float  # m
    bounds_min: tuple[float, float, float]
    bounds_max: tuple[float, float, float]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> world) from a quaternion in x, y, z, w order."""
    # Python floats for the arithmetic (numpy scalars give the same IEEE results, slower)
    x, y, z, w = (np.asarray(q, dtype=float) / np.linalg.norm(q)).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def lidar_points(obs: dict, lidar: LidarSpec, frame: str = "body") -> np.ndarray:
    """Point cloud (n, 3) in metres from an observation.

    frame="body": body frame, origin at the drone. frame="world-aligned": origin at
    the drone, axes of the world frame (the frame the planners fit in).
    frame="world": world frame. No-hit rays give points at `max_range`.
    """
    ranges = np.asarray(obs["lidar"], dtype=float)
    pts = ranges[:, None] * lidar.directions
    if frame == "body":
        return pts
    rot = quat_to_matrix(np.asarray(obs["state"])[QUAT])
    pts = pts @ rot.T
    if frame == "world-aligned":
        return pts
    if frame == "world":
        return pts + np.asarray(obs["state"])[POS]
    raise ValueError(f"frame must be 'body', 'world-aligned' or 'world', got {frame!r}")
