"""Quadrotor airframe parameters, rotor allocation and the first-order motor model.

Pure numpy: nothing here imports PyBullet. `sh_gym.sim.world` builds the rigid body
from `QuadrotorParams` and applies the forces computed here every physics step.

Frames: body x forward, y left, z up, origin at the centre of mass. Units: SI.

Default airframe: the UZH Robotics and Perception Group's 250-mm-class agile
quadrotor (Armattan Chameleon 6" frame, 5" propellers, about 0.75 kg) as used in

- L. Bauersfeld, E. Kaufmann, P. Foehn, S. Sun, D. Scaramuzza, "NeuroBEM: Hybrid
  Aerodynamic Quadrotor Model", RSS 2021 (mass 0.752 kg, motor time constant 33 ms;
  the dataset README gives the inertia diag(0.0025, 0.0021, 0.0043) kg m^2), and
- P. Foehn et al., "Agilicious: Open-source and open-hardware agile quadrotor for
  vision-based flight", Science Robotics 2022, whose open-source model (also hard-coded
  in Flightmare's `quadrotor_dynamics.cpp` as "the agilicious drone") gives the rotor
  positions (+-0.075, +-0.10) m (a 0.25 m motor-to-motor diagonal), the thrust map
  T = 1.562522e-6 * omega^2 N (omega in rad/s), a per-rotor thrust limit of 8.5 N and
  a rotor torque-to-thrust ratio kappa = 0.022 m (the MPC wrapper; Flightmare uses 0.016).

The linear drag coefficient is *not* from those sources: it is an assumed
0.3 N/(m/s) per axis (a drag acceleration of 0.4 m/s^2 at 1 m/s), of the order of
identified rotor-drag coefficients for quadrotors of this size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81  # m/s^2


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters of an X-configuration quadrotor.

    Attributes:
        mass: kg.
        inertia: principal moments of inertia about body x, y, z (kg m^2).
        rotor_positions: (x, y) of each rotor hub in the body frame (m), 4 rotors.
        rotor_spin: +1 for a rotor spinning counter-clockwise seen from above (its
            reaction torque on the body is clockwise, i.e. -z), -1 for clockwise.
        thrust_coeff: c_T in T = c_T * omega^2 (N s^2 / rad^2).
        torque_ratio: kappa in Q = kappa * T (m); rotor drag torque per unit thrust.
        motor_tau: first-order time constant of the rotor speed (s).
        max_rotor_thrust: thrust of one rotor at full speed (N).
        drag_coeff: linear drag force per unit velocity along body x, y, z (N s/m).
        prop_radius: propeller radius (m), used for the collision shape.
        body_half_extents: half extents of the central body box (m).
        agent_radius: radius (m) of the ball centred at the centre of mass that
            encloses the whole collision shape (body box and rotor disks).
    """

    mass: float = 0.752
    inertia: tuple[float, float, float] = (0.0025, 0.0021, 0.0043)
    rotor_positions: tuple[tuple[float, float], ...] = (
        (0.075, -0.10),  # front right
        (-0.075, 0.10),  # rear left
        (0.075, 0.10),  # front left
        (-0.075, -0.10),  # rear right
    )
    rotor_spin: tuple[int, int, int, int] = (1, 1, -1, -1)
    thrust_coeff: float = 1.562522e-6
    torque_ratio: float = 0.022
    motor_tau: float = 0.033
    max_rotor_thrust: float = 8.5
    drag_coeff: tuple[float, float, float] = (0.3, 0.3, 0.3)
    prop_radius: float = 0.0635
    body_half_extents: tuple[float, float, float] = (0.06, 0.04, 0.025)
    agent_radius: float = 0.2

    def __post_init__(self) -> None:
        if not (self.mass > 0 and min(self.inertia) > 0):
            raise ValueError(f"mass and inertia must be positive, got {self.mass}, {self.inertia}")
        if len(self.rotor_positions) != 4 or len(self.rotor_spin) != 4:
            raise ValueError("a quadrotor has exactly 4 rotor_positions and 4 rotor_spin entries")
        if sorted(self.rotor_spin) != [-1, -1, 1, 1]:
            raise ValueError(f"rotor_spin needs two +1 and two -1, got {self.rotor_spin}")
        for name in ("thrust_coeff", "torque_ratio", "motor_tau", "max_rotor_thrust"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if 4 * self.max_rotor_thrust <= self.mass * GRAVITY:
            raise ValueError("the rotors cannot lift the airframe (4 * max_rotor_thrust <= m g)")
        if self.shape_radius() > self.agent_radius + 1e-12:
            raise ValueError(
                f"agent_radius {self.agent_radius} m does not enclose the collision shape "
                f"(needs >= {self.shape_radius():.4f} m)"
            )

    def shape_radius(self) -> float:
        """Radius (m) of the smallest CoM-centred ball enclosing body box and rotor disks."""
        hub = max(math.hypot(x, y) for x, y in self.rotor_positions)
        rotor = math.hypot(hub + self.prop_radius, self.rotor_disk_height())
        body = float(np.linalg.norm(self.body_half_extents))
        return max(rotor, body)

    def rotor_disk_height(self) -> float:
        """Height (m) of the rotor disk centres above the centre of mass."""
        return self.body_half_extents[2]

    @property
    def hover_thrust(self) -> float:
        """Thrust of one rotor in hover (N)."""
        return self.mass * GRAVITY / 4.0

    @property
    def max_rotor_speed(self) -> float:
        """Rotor speed (rad/s) at `max_rotor_thrust`."""
        return math.sqrt(self.max_rotor_thrust / self.thrust_coeff)

    def allocation_matrix(self) -> np.ndarray:
        """A (4, 4) with [T, tau_x, tau_y, tau_z] = A @ rotor_thrusts (N, N m, body frame).

        Rotor i at (x_i, y_i) pushing +z gives tau_x = y_i T_i, tau_y = -x_i T_i; its
        reaction torque is tau_z = -spin_i * kappa * T_i.
        """
        xy = np.asarray(self.rotor_positions, dtype=float)
        spin = np.asarray(self.rotor_spin, dtype=float)
        return np.vstack([np.ones(4), xy[:, 1], -xy[:, 0], -spin * self.torque_ratio])


class MotorModel:
    """Four rotors with first-order speed dynamics: omega_dot = (omega_cmd - omega) / tau.

    Discretised exactly for a zero-order-held command over `dt` seconds.
    """

    def __init__(self, params: QuadrotorParams, dt: float) -> None:
        if not dt > 0:
            raise ValueError(f"dt must be positive, got {dt}")
        self.params = params
        self.alpha = 1.0 - math.exp(-dt / params.motor_tau)
        self.omega = [0.0, 0.0, 0.0, 0.0]
        self._spin = tuple(float(s) for s in params.rotor_spin)

    def reset_hover(self) -> None:
        """Set all rotors to the hover speed."""
        self.omega = [math.sqrt(self.params.hover_thrust / self.params.thrust_coeff)] * 4

    def step(self, thrust_cmd) -> tuple[list[float], float]:
        """Advance one step with per-rotor thrust commands (4 floats, N).

        Returns the rotor thrusts (4 floats, N) and the total yaw reaction torque
        (N m) about body z, both for the rotor speeds at the end of the step.
        Scalar arithmetic: this runs every physics step (see `controller`).
        """
        p = self.params
        c_t, t_max, a = p.thrust_coeff, p.max_rotor_thrust, self.alpha
        omega = self.omega
        thrusts = [0.0, 0.0, 0.0, 0.0]
        yaw = 0.0
        for i in range(4):
            w_cmd = math.sqrt(min(max(thrust_cmd[i], 0.0), t_max) / c_t)
            w = omega[i] + a * (w_cmd - omega[i])
            omega[i] = w
            thrusts[i] = c_t * w * w
            yaw -= self._spin[i] * thrusts[i]
        return thrusts, p.torque_ratio * yaw
