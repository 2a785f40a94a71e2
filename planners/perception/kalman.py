"""A constant-velocity Kalman filter in 3-D (position and velocity, world frame).

State x = [p (3) m, v (3) m/s], covariance P (6, 6) in those units. The motion model is
p' = p + v dt, v' = v, driven by white acceleration noise of standard deviation
`accel_std` (m/s^2) held over each interval (the discrete white-noise-acceleration
model, Bar-Shalom et al., "Estimation with Applications to Tracking", sec. 6.3.2). The
measurement is the position with isotropic noise of standard deviation `meas_std` (m).

Written here rather than taken from filterpy: the filter is a dozen lines, and filterpy's
released versions disagree about their state ordering (see NOTES.md); tests compare it
with the closed-form steady state and with a brute-force least-squares fit.
"""

from __future__ import annotations

import functools

import numpy as np

from planners.perception import track_kernels


def cv_transition(dt: float) -> np.ndarray:
    """F (6, 6) of the constant-velocity model over dt (s)."""
    f = np.eye(6)
    f[0:3, 3:6] = dt * np.eye(3)
    return f


def cv_process_noise(dt: float, accel_std: float) -> np.ndarray:
    """Q (6, 6): white acceleration of std `accel_std` (m/s^2) held over dt (s)."""
    g = np.array([0.5 * dt * dt, dt])
    q1 = np.outer(g, g) * accel_std**2  # per axis, [p, v]
    q = np.zeros((6, 6))
    for i in range(3):
        q[np.ix_([i, i + 3], [i, i + 3])] = q1
    return q


@functools.lru_cache(maxsize=32)
def _model(dt: float, accel_std: float) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) for dt (s), read-only and shared: every track of a scan predicts over the
    same period, so they are built once instead of once per track."""
    out = (cv_transition(dt), cv_process_noise(dt, accel_std))
    for a in out:
        a.setflags(write=False)
    return out


class ConstantVelocityKF:
    """One track's filter: `predict(dt)`, then `update(z, meas_std)` with a position z (3,).

    position: initial position (3,) m. pos_std (m), vel_std (m/s): initial standard
    deviations (the velocity starts at 0, unknown within vel_std). accel_std (m/s^2):
    process noise (see the module docstring).
    """

    def __init__(self, position, pos_std: float, vel_std: float, accel_std: float) -> None:
        p = np.asarray(position, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise ValueError(f"position must be 3 finite numbers, got {position!r}")
        for name, value in (("pos_std", pos_std), ("vel_std", vel_std), ("accel_std", accel_std)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        self.x = np.concatenate([p, np.zeros(3)])
        self.P = np.diag([pos_std**2] * 3 + [vel_std**2] * 3)
        self.accel_std = float(accel_std)

    @property
    def position(self) -> np.ndarray:
        return self.x[0:3]

    @property
    def velocity(self) -> np.ndarray:
        return self.x[3:6]

    def predict(self, dt: float) -> None:
        """Propagate the state and covariance dt (s) ahead (dt >= 0)."""
        if not (np.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be >= 0 s, got {dt!r}")
        f, q = _model(float(dt), self.accel_std)
        self.x = f @ self.x
        self.P = f @ self.P @ f.T + q

    def innovation(self, z) -> tuple[np.ndarray, np.ndarray]:
        """(y = z - p (3,), S (3, 3) without the measurement noise) for gating."""
        return np.asarray(z, dtype=float).reshape(3) - self.x[0:3], self.P[0:3, 0:3]

    def update(self, z, meas_std) -> None:
        """Fuse a position measurement z (3,) m with noise std meas_std (m): a number
        (isotropic) or one per world axis (3,), independent."""
        if track_kernels.compiled():  # the same arithmetic in one compiled call
            r = np.empty(3)
            r[:] = np.asarray(meas_std, dtype=float) ** 2  # a number or (3,), else raises
            z = np.asarray(z, dtype=float).reshape(3)
            self.x, self.P = track_kernels.kf_update(self.x, self.P, z, r)
            return
        r = np.broadcast_to(np.asarray(meas_std, dtype=float) ** 2, (3,))
        y, s = self.innovation(z)
        s = s + np.diag(r)
        k = np.linalg.solve(s, self.P[0:3, :]).T  # (6, 3) = P H' S^-1 (S symmetric)
        self.x = self.x + k @ y
        i_kh = np.eye(6)
        i_kh[:, 0:3] -= k
        # Joseph form: stays symmetric positive definite under rounding
        self.P = i_kh @ self.P @ i_kh.T + (k * r) @ k.T
