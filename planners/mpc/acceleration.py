"""Keep the plan's accelerations inside what the env's controller can deliver.

The MPC's model `v_dot = (k u - v) / tau` (world frame, per axis) asks for an
acceleration `a = (k u - v) / tau` (m/s^2) at the start of every step; inside the
step it decays as exp(-s / tau) along the same direction. The env's controller caps
its acceleration to the tilt cone `|a_xy| <= (g + a_z) tan(max_tilt)` and
`-max_descent <= a_z <= max_climb` (`sh_gym.contract.AccelerationLimits`); a plan that
asks for more is one the drone cannot fly (a full-speed reversal asks for up to
(k 2 + 2) / tau = 9.5 m/s^2 per axis, the cap is about 6.7 m/s^2 horizontally).

Checking the start of each constant-input piece is enough: a(s) = c a(0) with
0 < c <= 1, and both the cone and the vertical bounds are closed under that scaling
(the cone: c |a_xy| - c a_z tan <= g tan holds for c <= 1 when it holds at c = 1).
The braking segment after the horizon (`planners.mpc.problem`, input 0) starts at
a = -v_N / tau and is checked the same way.

`scale` in (0, 1] shrinks the envelope (default 0.85): the controller adds a drag
feed-forward (about 0.8 m/s^2 at 2 m/s) inside the same cap, and its attitude loop lags.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

DEFAULT_SCALE = 0.85


def model_acceleration(u: Any, v: Any, k: float, tau: float) -> Any:
    """a = (k u - v) / tau (m/s^2) at the start of a step with input u and velocity v
    (m/s, world); numpy arrays (..., 3) or CasADi columns (3, 1)."""
    return (k * u - v) / tau


def cone_rows(
    a: Any, limits: Any, scale: float = DEFAULT_SCALE
) -> tuple[Any, np.ndarray, np.ndarray]:
    """CasADi rows (expr, lb, ub) that hold iff a (3, 1) lies in the shrunk envelope.

    Rows: a_z in [-scale a_desc, scale a_climb]; scale (g + a_z) tan - |a_xy|_delta >= 0,
    a concave function (so a convex set, which SQP linearises safely), with the norm
    smoothed as sqrt(|a_xy|^2 + delta^2), delta = 1e-3 m/s^2 (conservative by delta).
    """
    tan = float(np.tan(limits.max_tilt))
    g = float(limits.gravity)
    cone = scale * (g + a[2]) * tan - ca.sqrt(a[0] ** 2 + a[1] ** 2 + 1e-6)
    expr = ca.vertcat(a[2], cone)
    lb = np.array([-scale * limits.max_descent_accel, 0.0])
    ub = np.array([scale * limits.max_climb_accel, np.inf])
    return expr, lb, ub


def limit_command(
    u: np.ndarray, v: np.ndarray, k: float, tau: float, limits: Any, scale: float = DEFAULT_SCALE
) -> np.ndarray:
    """The command (3,) m/s nearest `u` along the segment from the no-acceleration command
    v / k to u whose model acceleration lies in the shrunk envelope (bisection on the
    fraction; the envelope is convex, so the feasible fractions are an interval [0, t*])."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    hold = v / k
    if limits.contains(model_acceleration(u, v, k, tau), scale):
        return u
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        a = model_acceleration(hold + mid * (u - hold), v, k, tau)
        lo, hi = (mid, hi) if limits.contains(a, scale) else (lo, mid)
    return hold + lo * (u - hold)
