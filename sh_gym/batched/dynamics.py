"""The drone's physics step for N worlds at once, as PyBullet integrates it (numba).

Per world and physics step (1 / physics_hz s), in the order the PyBullet env runs it:

1. the cascaded controller (`sh_gym.sim.controller`, same arithmetic) turns the command
   into rotor thrust commands; the first-order motors (`sh_gym.sim.quadrotor.MotorModel`)
   give the rotor thrusts and the yaw reaction torque;
2. forces: thrusts along body z at the rotor hubs, linear body-frame drag at the CoM,
   the yaw torque, gravity; no damping (the env sets PyBullet's linear and angular
   damping, 0.04 by default, to 0);
3. Bullet's btMultiBody step for a free base with no joints (read in bullet3's
   `btMultiBody.cpp`): semi-implicit Euler. Linear: v += dt F / m (world). Angular, in
   the body frame with the principal inertia J: w_b += dt J^-1 (tau_b - w_b x J w_b),
   then back to world. Then p += dt v and the orientation by the exponential map of the
   *new* world angular velocity, q <- [sin(|w| dt / 2) w / |w|, cos(|w| dt / 2)] q,
   normalised (Bullet's Taylor form below |w| = 0.001 rad/s);
4. moving obstacles advance to the new time; contact is decided on the poses at the
   start of the step, as Bullet's collision detection runs before its integration,
   and a contact ends the decision step (the env's `break`). A contact is a penetration,
   or with `prm[CONTACT_MARGIN]` > 0 (a training option) a distance <= that margin.

PyBullet would also apply a contact impulse in the step that first touches; that step
ends the episode, so only its final pose can differ between the backends.

State arrays (world frame, SI): pos (N, 3), vel (N, 3), quat (N, 4) x, y, z, w
(body -> world), ang (N, 3) angular velocity, rotor (N, 4) rotor speeds (rad/s),
yaw_des (N,) desired heading (rad), t (N,) sim time (s).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from sh_gym.batched import params as P
from sh_gym.batched.collision import drone_contact
from sh_gym.batched.quat import quat_to_matrix
from sh_gym.batched.scene import update_centres

VELOCITY, THRUST_RATES = 0, 1


@njit(cache=True, inline="always")
def _rate_loop(prm, mixer, wx, wy, wz, thrust, odx, ody, odz, out):
    """Body-rate loop: rotor thrust commands (N) into out (4,)."""
    mx, my, mz = prm[P.RATE_X], prm[P.RATE_Y], prm[P.RATE_Z]
    dx = min(max(odx, -mx), mx) - wx
    dy = min(max(ody, -my), my) - wy
    dz = min(max(odz, -mz), mz) - wz
    jx, jy, jz = prm[P.JX], prm[P.JY], prm[P.JZ]
    kx, ky, kz = jx * prm[P.KRATE_X], jy * prm[P.KRATE_Y], jz * prm[P.KRATE_Z]
    hx, hy, hz = jx * wx, jy * wy, jz * wz
    tx = kx * dx + (wy * hz - wz * hy)
    ty = ky * dy + (wz * hx - wx * hz)
    tz = kz * dz + (wx * hy - wy * hx)
    for i in range(4):
        out[i] = mixer[i, 0] * thrust + mixer[i, 1] * tx + mixer[i, 2] * ty + mixer[i, 3] * tz


@njit(cache=True)
def velocity_controller(prm, mixer, vel, R, wx, wy, wz, cmd, yaw_des, out):
    """Velocity/yaw-rate command (cmd: vx, vy, vz m/s, yaw rate rad/s) -> thrusts in out.

    Returns the new desired heading (rad). Same operations as
    `sh_gym.sim.controller.VelocityController.rotor_thrusts`.
    """
    r00, r01, r02 = R[0], R[1], R[2]
    r10, r11, r12 = R[3], R[4], R[5]
    r20, r21, r22 = R[6], R[7], R[8]
    vx, vy, vz = vel[0], vel[1], vel[2]
    m = prm[P.MASS]
    cx, cy, cz = prm[P.DRAG_X] / m, prm[P.DRAG_Y] / m, prm[P.DRAG_Z] / m
    bx = cx * (r00 * vx + r10 * vy + r20 * vz)
    by = cy * (r01 * vx + r11 * vy + r21 * vz)
    bz = cz * (r02 * vx + r12 * vy + r22 * vz)
    kv = prm[P.K_VEL]
    ax = kv * (cmd[0] - vx) + r00 * bx + r01 * by + r02 * bz
    ay = kv * (cmd[1] - vy) + r10 * bx + r11 * by + r12 * bz
    az = kv * (cmd[2] - vz) + r20 * bx + r21 * by + r22 * bz
    az = min(max(az, -prm[P.MAX_DESCENT]), prm[P.MAX_CLIMB])
    fz = az + prm[P.G]
    a_h = math.hypot(ax, ay)
    a_h_max = fz * prm[P.TAN_TILT]
    if a_h > a_h_max:
        ax, ay = ax * a_h_max / a_h, ay * a_h_max / a_h
    yaw_rate = cmd[3]
    yaw = (yaw_des + yaw_rate * prm[P.DT] + math.pi) % (2 * math.pi) - math.pi
    n = math.sqrt(ax * ax + ay * ay + fz * fz)
    b3x, b3y, b3z = ax / n, ay / n, fz / n
    cy_, sy_ = math.cos(yaw), math.sin(yaw)
    b2x, b2y, b2z = -b3z * sy_, b3z * cy_, b3x * sy_ - b3y * cy_
    n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
    b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
    e21 = b3x * r01 + b3y * r11 + b3z * r21
    e12 = b2x * r02 + b2y * r12 + b2z * r22
    e02 = b1x * r02 + b1y * r12 + b1z * r22
    e20 = b3x * r00 + b3y * r10 + b3z * r20
    e10 = b2x * r00 + b2y * r10 + b2z * r20
    e01 = b1x * r01 + b1y * r11 + b1z * r21
    odx = -prm[P.KATT_X] * 0.5 * (e21 - e12)
    ody = -prm[P.KATT_Y] * 0.5 * (e02 - e20)
    odz = -prm[P.KATT_Z] * 0.5 * (e10 - e01) + yaw_rate * r22
    thrust = m * (ax * r02 + ay * r12 + fz * r22)
    _rate_loop(prm, mixer, wx, wy, wz, thrust, odx, ody, odz, out)
    return yaw


@njit(cache=True)
def physics_step(prm, rotors, mixer, pos, vel, q, ang, rotor, yaw_des, cmd, mode, R, thr):
    """One physics step of one world (arrays of that world, updated in place).

    `cmd` (4,) is the scaled command: velocity mode (vx, vy, vz, yaw rate), thrust-rates
    mode (collective thrust N, body rates rad/s). `R` (9,) and `thr` (4,) are scratch.
    Returns the new desired heading.
    """
    quat_to_matrix(q, R)
    # body-frame angular velocity, as the env computes it from PyBullet's world one
    wbx = R[0] * ang[0] + R[3] * ang[1] + R[6] * ang[2]
    wby = R[1] * ang[0] + R[4] * ang[1] + R[7] * ang[2]
    wbz = R[2] * ang[0] + R[5] * ang[1] + R[8] * ang[2]
    if mode == VELOCITY:
        yaw_des = velocity_controller(prm, mixer, vel, R, wbx, wby, wbz, cmd, yaw_des, thr)
    else:
        _rate_loop(prm, mixer, wbx, wby, wbz, cmd[0], cmd[1], cmd[2], cmd[3], thr)
    # first-order motors
    c_t, a, t_max = prm[P.C_T], prm[P.ALPHA], prm[P.T_MAX]
    total = 0.0
    tau_x = tau_y = yaw = 0.0
    for i in range(4):
        w_cmd = math.sqrt(min(max(thr[i], 0.0), t_max) / c_t)
        w = rotor[i] + a * (w_cmd - rotor[i])
        rotor[i] = w
        t_i = c_t * w * w
        total += t_i
        tau_x += rotors[i, 1] * t_i
        tau_y -= rotors[i, 0] * t_i
        yaw -= rotors[i, 2] * t_i
    tau_z = prm[P.KAPPA] * yaw
    # body-frame force: thrust plus linear drag on the pre-step body velocity
    vbx = R[0] * vel[0] + R[3] * vel[1] + R[6] * vel[2]
    vby = R[1] * vel[0] + R[4] * vel[1] + R[7] * vel[2]
    vbz = R[2] * vel[0] + R[5] * vel[1] + R[8] * vel[2]
    fbx, fby, fbz = -prm[P.DRAG_X] * vbx, -prm[P.DRAG_Y] * vby, total - prm[P.DRAG_Z] * vbz
    m, dt = prm[P.MASS], prm[P.DT]
    fx = R[0] * fbx + R[1] * fby + R[2] * fbz
    fy = R[3] * fbx + R[4] * fby + R[5] * fbz
    fz = R[6] * fbx + R[7] * fby + R[8] * fbz - m * prm[P.G]
    vel[0] += dt * fx / m
    vel[1] += dt * fy / m
    vel[2] += dt * fz / m
    # Euler's equations in the body frame (Bullet's gyroscopic term is on)
    jx, jy, jz = prm[P.JX], prm[P.JY], prm[P.JZ]
    ax_ = (tau_x - (wby * jz * wbz - wbz * jy * wby)) / jx
    ay_ = (tau_y - (wbz * jx * wbx - wbx * jz * wbz)) / jy
    az_ = (tau_z - (wbx * jy * wby - wby * jx * wbx)) / jz
    ang[0] += dt * (R[0] * ax_ + R[1] * ay_ + R[2] * az_)
    ang[1] += dt * (R[3] * ax_ + R[4] * ay_ + R[5] * az_)
    ang[2] += dt * (R[6] * ax_ + R[7] * ay_ + R[8] * az_)
    for b in range(3):
        pos[b] += dt * vel[b]
    _integrate_quat(q, ang, dt)
    return yaw_des


@njit(cache=True, inline="always")
def _integrate_quat(q, w, dt):
    """q <- exp(w dt / 2) q, normalised: Bullet's `pQuatUpdateFun` for a base body."""
    wx, wy, wz = w[0], w[1], w[2]
    ang = math.sqrt(wx * wx + wy * wy + wz * wz)
    if ang * dt > 0.25 * math.pi:
        ang = 0.25 * math.pi / dt
    if ang < 0.001:
        k = 0.5 * dt - (dt * dt * dt) * 0.020833333333 * ang * ang
    else:
        k = math.sin(0.5 * ang * dt) / ang
    ax, ay, az, aw = wx * k, wy * k, wz * k, math.cos(ang * dt * 0.5)
    x, y, z, s = q[0], q[1], q[2], q[3]
    nx = aw * x + ax * s + ay * z - az * y
    ny = aw * y + ay * s + az * x - ax * z
    nz = aw * z + az * s + ax * y - ay * x
    ns = aw * s - ax * x - ay * y - az * z
    n = math.sqrt(nx * nx + ny * ny + nz * nz + ns * ns)
    q[0], q[1], q[2], q[3] = nx / n, ny / n, nz / n, ns / n


@njit(cache=True)
def advance_world(
    prm, rotors, mixer, substeps, mode, cmd,
    pos, vel, quat, ang, rotor, yaw_des, t,
    n_obs, okind, oc0, oc, orot, osz, obr, omk, omv, omext,
):  # fmt: skip
    """One world's decision step (arrays of that world; `yaw_des`, `t` are (1,) views).

    Returns True when the drone touched an obstacle or the floor (stopping at that
    physics step).
    """
    R = np.empty(9)
    thr = np.empty(4)
    for _ in range(substeps):
        quat_to_matrix(quat, R)
        hit = drone_contact(pos, R, prm, rotors, n_obs, okind, oc, orot, osz, obr)
        yaw_des[0] = physics_step(
            prm, rotors, mixer, pos, vel, quat, ang, rotor, yaw_des[0], cmd, mode, R, thr
        )
        t[0] += prm[P.DT]
        update_centres(n_obs, oc0, omk, omv, omext, t[0], oc)
        if hit:
            return True
    return False


@njit(cache=True, parallel=True, nogil=True)
def step_worlds(
    prm, rotors, mixer, substeps, mode, cmd, active,
    pos, vel, quat, ang, rotor, yaw_des, t,
    n_obs, okind, oc0, oc, orot, osz, obr, omk, omv, omext, collided,
):  # fmt: skip
    """Advance every active world by `substeps` physics steps (one decision step).

    `cmd` (N, 4) scaled commands; `active` (N,) bool; obstacle arrays of
    `sh_gym.batched.scene.Scene`. Sets `collided[i]` when world i's drone touches an
    obstacle or the floor (and stops that world at that physics step). The per-world
    work is a serial function: numba's parallel transforms made it 30x slower inline.
    """
    for i in prange(pos.shape[0]):
        collided[i] = False
        if active[i]:
            collided[i] = advance_world(
                prm, rotors, mixer, substeps, mode, cmd[i],
                pos[i], vel[i], quat[i], ang[i], rotor[i], yaw_des[i : i + 1], t[i : i + 1],
                n_obs[i], okind[i], oc0[i], oc[i], orot[i], osz[i], obr[i], omk[i], omv[i],
                omext[i],
            )  # fmt: skip
