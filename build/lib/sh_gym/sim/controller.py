"""Cascaded low-level flight controller: velocity -> attitude -> body rate / thrust.

Pure numpy (no PyBullet), run once per physics step by the env. Units: SI;
world frame z up; body frame x forward, y left, z up; `rot` is the body-to-world
rotation matrix and angular velocities are in the body frame.

Loops (each a proportional loop, bandwidths separated by about 3x):

1. velocity: a_des = K_v (v_cmd - v) + drag feed-forward, tilt- and climb-limited;
2. attitude (geometric, on SO(3), Lee et al. 2010): the desired body z axis is the
   direction of m (a_des + g e_z), the desired heading is the integral of the
   yaw-rate command; omega_des = -K_att * e_R + yaw-rate feed-forward;
3. body rate: tau = J K_rate (omega_des - omega) + omega x J omega; collective
   thrust T = m (a_des + g e_z) . b_z; rotor thrusts from the inverse allocation.

The closed loop from v_cmd to v behaves like a first-order lag; its gain `k` and
time constant `tau` are identified by `sh_gym.identify`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sh_gym.sim.quadrotor import GRAVITY, QuadrotorParams


@dataclass(frozen=True)
class ControllerGains:
    """Gains and limits of the cascaded controller.

    Attributes:
        k_vel: velocity-loop gain (1/s), the same on all axes so one first-order
            model describes every axis.
        k_att: attitude-loop gains about body x, y, z (1/s).
        k_rate: body-rate-loop gains about body x, y, z (1/s).
        max_tilt: largest tilt of the thrust axis from vertical (rad).
        max_climb_accel: largest upward acceleration command (m/s^2).
        max_descent_accel: largest downward acceleration command (m/s^2), < g.
        max_rate: body-rate command limits about x, y, z (rad/s).
    """

    k_vel: float = 2.5
    k_att: tuple[float, float, float] = (12.0, 12.0, 4.0)
    k_rate: tuple[float, float, float] = (30.0, 30.0, 10.0)
    max_tilt: float = 0.6
    max_climb_accel: float = 6.0
    max_descent_accel: float = 6.0
    max_rate: tuple[float, float, float] = (8.0, 8.0, 3.0)

    def __post_init__(self) -> None:
        if not self.k_vel > 0 or min(self.k_att) <= 0 or min(self.k_rate) <= 0:
            raise ValueError("controller gains must be positive")
        if not 0 < self.max_tilt < math.pi / 2:
            raise ValueError(f"max_tilt must be in (0, pi/2) rad, got {self.max_tilt}")
        if not 0 < self.max_descent_accel < GRAVITY:
            raise ValueError("max_descent_accel must be in (0, g)")
        if self.max_climb_accel <= 0 or min(self.max_rate) <= 0:
            raise ValueError("max_climb_accel and max_rate must be positive")


def _mat3(rot) -> tuple:
    """Row-major 9-tuple of a rotation given as (3, 3) array or 9-sequence."""
    if isinstance(rot, np.ndarray):
        return tuple(rot.reshape(9).tolist())
    return tuple(rot)


class RateController:
    """Inner loop: body-rate and collective-thrust commands -> rotor thrusts (N).

    Written in scalar float arithmetic: on 3-vectors, Python floats are about ten
    times faster than numpy's per-call overhead, and this runs every physics step.
    """

    def __init__(self, params: QuadrotorParams, gains: ControllerGains) -> None:
        self.params = params
        self.gains = gains
        self._j = tuple(float(x) for x in params.inertia)
        self._jk = tuple(j * k for j, k in zip(self._j, gains.k_rate, strict=True))
        self._mixer = tuple(
            tuple(row) for row in np.linalg.inv(params.allocation_matrix()).tolist()
        )
        self._max_rate = tuple(float(x) for x in gains.max_rate)

    def rotor_thrusts(self, omega, thrust: float, omega_des) -> tuple[float, float, float, float]:
        """Rotor thrust commands (N) for collective `thrust` (N) and body rates (rad/s).

        `omega` and `omega_des` are 3-sequences in the body frame; `omega_des` is
        clipped to `ControllerGains.max_rate`.
        """
        wx, wy, wz = omega
        mx, my, mz = self._max_rate
        dx = min(max(omega_des[0], -mx), mx) - wx
        dy = min(max(omega_des[1], -my), my) - wy
        dz = min(max(omega_des[2], -mz), mz) - wz
        jx, jy, jz = self._j
        kx, ky, kz = self._jk
        hx, hy, hz = jx * wx, jy * wy, jz * wz  # angular momentum J omega
        tx = kx * dx + (wy * hz - wz * hy)
        ty = ky * dy + (wz * hx - wx * hz)
        tz = kz * dz + (wx * hy - wy * hx)
        return tuple(m0 * thrust + m1 * tx + m2 * ty + m3 * tz for m0, m1, m2, m3 in self._mixer)


class VelocityController:
    """Velocity (world) and yaw-rate commands -> rotor thrusts, via attitude and rate loops.

    Scalar float arithmetic for speed (see `RateController`).
    """

    def __init__(self, params: QuadrotorParams, gains: ControllerGains, dt: float) -> None:
        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt}")
        self.params = params
        self.gains = gains
        self.dt = dt
        self.rate = RateController(params, gains)
        self._drag_over_m = tuple(d / params.mass for d in params.drag_coeff)
        self._tan_tilt = math.tan(gains.max_tilt)
        self.yaw_des = 0.0

    def reset(self, yaw: float) -> None:
        """Start a new episode with desired heading `yaw` (rad)."""
        self.yaw_des = float(yaw)

    def rotor_thrusts(self, vel, rot, omega, v_cmd, yaw_rate_cmd: float) -> tuple:
        """Rotor thrust commands (4 floats, N).

        Args:
            vel: velocity (3,), world frame, m/s.
            rot: body-to-world rotation, (3, 3) array or row-major 9-sequence.
            omega: angular velocity (3,), body frame, rad/s.
            v_cmd: commanded velocity (3,), world frame, m/s.
            yaw_rate_cmd: commanded yaw rate, rad/s.
        """
        g = self.gains
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _mat3(rot)
        vx, vy, vz = vel
        # 1. velocity loop, with feed-forward of the body-frame linear drag
        cx, cy, cz = self._drag_over_m
        bx = cx * (r00 * vx + r10 * vy + r20 * vz)
        by = cy * (r01 * vx + r11 * vy + r21 * vz)
        bz = cz * (r02 * vx + r12 * vy + r22 * vz)
        ax = g.k_vel * (v_cmd[0] - vx) + r00 * bx + r01 * by + r02 * bz
        ay = g.k_vel * (v_cmd[1] - vy) + r10 * bx + r11 * by + r12 * bz
        az = g.k_vel * (v_cmd[2] - vz) + r20 * bx + r21 * by + r22 * bz
        az = min(max(az, -g.max_descent_accel), g.max_climb_accel)
        fz = az + GRAVITY  # specific force, m/s^2
        a_h = math.hypot(ax, ay)
        a_h_max = fz * self._tan_tilt
        if a_h > a_h_max:
            ax, ay = ax * a_h_max / a_h, ay * a_h_max / a_h

        # 2. geometric attitude loop; desired axes b1, b2, b3 (world)
        yaw = (self.yaw_des + yaw_rate_cmd * self.dt + math.pi) % (2 * math.pi) - math.pi
        self.yaw_des = yaw
        n = math.sqrt(ax * ax + ay * ay + fz * fz)
        b3x, b3y, b3z = ax / n, ay / n, fz / n
        cy_, sy_ = math.cos(yaw), math.sin(yaw)
        b2x, b2y, b2z = -b3z * sy_, b3z * cy_, b3x * sy_ - b3y * cy_  # b3 x (cos, sin, 0)
        n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
        b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
        b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
        # E = R_des^T R; e_R = vee(E - E^T) / 2
        e21 = b3x * r01 + b3y * r11 + b3z * r21
        e12 = b2x * r02 + b2y * r12 + b2z * r22
        e02 = b1x * r02 + b1y * r12 + b1z * r22
        e20 = b3x * r00 + b3y * r10 + b3z * r20
        e10 = b2x * r00 + b2y * r10 + b2z * r20
        e01 = b1x * r01 + b1y * r11 + b1z * r21
        kax, kay, kaz = g.k_att
        omega_des = (
            -kax * 0.5 * (e21 - e12),
            -kay * 0.5 * (e02 - e20),
            -kaz * 0.5 * (e10 - e01) + yaw_rate_cmd * r22,
        )
        # 3. collective thrust along the current body z, then the rate loop
        thrust = self.params.mass * (ax * r02 + ay * r12 + fz * r22)
        return self.rate.rotor_thrusts(omega, thrust, omega_des)
