"""Orthonormal real spherical harmonics, evaluated from unit vectors (numpy and CasADi).

Convention (the Kurz/Pfaff/Hanebeck "signless" real SH, also sphericart's):

* angles: ``theta`` is the polar angle from +z in [0, pi], ``phi`` the azimuth from +x
  towards +y; a unit vector is ``u = (sin t cos p, sin t sin p, cos t)``;
* **no** Condon-Shortley phase: ``Y_l^m`` for ``m > 0`` is positive for small ``theta``
  and ``phi = 0``;
* ``Y_l^0  = N_l^0 P_l(cos t)``,
  ``Y_l^m  = sqrt(2) N_l^m P_l^m(cos t) cos(m p)``       for ``m > 0``,
  ``Y_l^-m = sqrt(2) N_l^m P_l^m(cos t) sin(m p)``       for ``m > 0``,
  with ``N_l^m = sqrt((2l+1)/(4 pi) (l-m)!/(l+m)!)`` and ``P_l^m`` the associated Legendre
  function without the ``(-1)^m`` phase;
* orthonormal on the unit sphere: ``int Y_j Y_k dOmega = delta_jk``; ``Y_0^0 = 1/sqrt(4 pi)``;
* column / coefficient index ``j = l**2 + l + m`` (``m = -l..l``), ``(L+1)**2`` columns.

Evaluation is the Cartesian (homogeneous polynomial) form: with ``u = (x, y, z)``,
``sin^m(t) cos(m p) + i sin^m(t) sin(m p) = (x + i y)^m`` and
``P_l^m(z) = sin^m(t) Q_l^m(z)`` where ``Q_l^m = d^m P_l / dz^m`` is a polynomial in ``z``.
``Q`` is carried fully normalised (``Qbar_l^m = N_l^m Q_l^m``) by the standard
three-term recurrences, so no factorial is ever formed and ``L = 20`` (and beyond) is
accurate to rounding. The recurrences use only ``+``, ``-`` and ``*``, so one function
(:func:`_sh_terms`) serves numpy arrays and CasADi ``SX``/``MX`` scalars alike: the MPC
evaluates exactly the polynomial the fit used, without ``atan2``/``acos`` singularities.

:func:`real_sh_angular` is an independent trigonometric implementation from
``(theta, phi)``; the tests check the two against each other and against SciPy.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["n_coefficients", "sh_index", "real_sh", "real_sh_casadi", "real_sh_angular"]


def n_coefficients(order: int) -> int:
    """Number of real SH functions up to degree ``order``: ``(order + 1)**2``."""
    return (order + 1) ** 2


def sh_index(l: int, m: int) -> int:
    """Column of ``Y_l^m``: ``l**2 + l + m``."""
    if not -l <= m <= l:
        raise ValueError(f"need -l <= m <= l, got l={l}, m={m}")
    return l * l + l + m


# `real_sh` evaluates through the numba kernel (`planners.sh.basis_kernels`) where numba
# imports; set False to force the numpy path (benchmarks of the old path, tests).
_COMPILED = True


def _check_order(order: int) -> int:
    if isinstance(order, bool) or int(order) != order or order < 0:
        raise ValueError(f"order must be a non-negative integer, got {order!r}")
    return int(order)


def _mm_factor(m: int) -> float:
    """``Qbar_m^m / Qbar_{m-1}^{m-1} = sqrt((2m+1)/(2m))``."""
    return math.sqrt((2.0 * m + 1.0) / (2.0 * m))


def _a(l: int, m: int) -> float:
    return math.sqrt((4.0 * l * l - 1.0) / (l * l - m * m))


def _b(l: int, m: int) -> float:
    return math.sqrt(
        (2.0 * l + 1.0) * ((l - 1.0) ** 2 - m * m) / ((2.0 * l - 3.0) * (l * l - m * m))
    )


def _sh_terms(order: int, x: Any, y: Any, z: Any, one: Any) -> list[Any]:
    """The ``(order+1)**2`` real SH values as a list, index ``l**2 + l + m``.

    ``x, y, z`` are the components of a unit vector (numpy arrays or CasADi scalars),
    ``one`` is a backend "1" of the right shape. Only ring operations are used.
    """
    sqrt2 = math.sqrt(2.0)
    terms: list[Any] = [None] * n_coefficients(order)
    # Fully normalised Qbar_m^m (a constant times one); c, s = Re, Im of (x + i y)^m.
    qmm = one * (1.0 / math.sqrt(4.0 * math.pi))
    c, s = one, one * 0.0
    for m in range(order + 1):
        if m > 0:
            qmm = qmm * _mm_factor(m)
            c, s = x * c - y * s, y * c + x * s
        # Degree recurrence in l for this m: Qbar_l^m = a z Qbar_{l-1}^m - b Qbar_{l-2}^m.
        q_prev2, q_prev = None, qmm
        for l in range(m, order + 1):
            if l == m:
                q = qmm
            elif l == m + 1:
                q = z * q_prev * math.sqrt(2.0 * m + 3.0)
            else:
                q = z * q_prev * _a(l, m) - q_prev2 * _b(l, m)
            if l > m:
                q_prev2, q_prev = q_prev, q
            if m == 0:
                terms[l * l + l] = q
            else:
                terms[l * l + l + m] = q * c * sqrt2
                terms[l * l + l - m] = q * s * sqrt2
    return terms


def real_sh(order: int, directions: np.ndarray) -> np.ndarray:
    """Real orthonormal SH up to degree ``order`` at unit vectors ``directions``.

    Args:
        order: maximum degree ``L >= 0``.
        directions: ``(n, 3)`` unit vectors (any frame; the convention is relative to its
            axes, ``z`` the pole, ``x`` the zero azimuth). Not renormalised: for non-unit
            input the result is the homogeneous polynomial, not ``Y`` at ``u/|u|``.

    Returns:
        ``(n, (order + 1)**2)`` float64, column ``l**2 + l + m``.
    """
    order = _check_order(order)
    u = np.asarray(directions, dtype=np.float64)
    if u.ndim != 2 or u.shape[1] != 3:
        raise ValueError(f"directions must have shape (n, 3), got {u.shape}")
    from planners.sh import basis_kernels

    if _COMPILED and basis_kernels.available():
        return basis_kernels.real_sh_kernel(order, u)  # the same values, bit for bit
    return real_sh_numpy(order, u)


def real_sh_numpy(order: int, directions: np.ndarray) -> np.ndarray:
    """`real_sh` on the vectorised numpy path (the reference the compiled kernel matches)."""
    u = np.asarray(directions, dtype=np.float64)
    x, y, z = u[:, 0], u[:, 1], u[:, 2]
    terms = _sh_terms(_check_order(order), x, y, z, np.ones(u.shape[0]))
    return np.stack(terms, axis=1)


def real_sh_casadi(order: int, u: Any) -> Any:
    """Symbolic real SH column ``((order+1)**2, 1)`` for a CasADi 3x1 ``SX``/``MX`` unit vector.

    Same polynomial code path as :func:`real_sh`. ``r_SH(u) = coeffs @ real_sh_casadi(L, u)``
    (``casadi.dot`` / ``mtimes`` with a constant row of coefficients).
    """
    import casadi as ca

    order = _check_order(order)
    if u.shape not in ((3, 1), (1, 3)):
        raise ValueError(f"u must be a 3x1 casadi vector, got shape {u.shape}")
    x, y, z = u[0], u[1], u[2]
    terms = _sh_terms(order, x, y, z, 1.0 + 0.0 * x)
    return ca.vertcat(*terms)


def real_sh_angular(order: int, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Real SH from angles (polar ``theta`` from +z, azimuth ``phi`` from +x), trigonometric path.

    Independent of :func:`real_sh` (normalised associated Legendre recurrence in
    ``cos(theta)``/``sin(theta)`` and ``cos(m phi)``/``sin(m phi)``); used as a cross-check
    and for plotting on angle grids. Returns ``(n, (order+1)**2)`` for flat ``theta, phi``.
    """
    order = _check_order(order)
    th = np.asarray(theta, dtype=np.float64).ravel()
    ph = np.asarray(phi, dtype=np.float64).ravel()
    if th.shape != ph.shape:
        raise ValueError(f"theta and phi must have the same size, got {th.shape}, {ph.shape}")
    ct, st = np.cos(th), np.sin(th)
    out = np.empty((th.size, n_coefficients(order)))
    pmm = np.full(th.size, 1.0 / math.sqrt(4.0 * math.pi))  # normalised Pbar_m^m
    for m in range(order + 1):
        if m > 0:
            pmm = pmm * st * _mm_factor(m)
        p_prev2: np.ndarray | None = None
        p_prev = pmm
        for l in range(m, order + 1):
            if l == m:
                p = pmm
            elif l == m + 1:
                p = ct * p_prev * math.sqrt(2.0 * m + 3.0)
            else:
                assert p_prev2 is not None
                p = ct * p_prev * _a(l, m) - p_prev2 * _b(l, m)
            if l > m:
                p_prev2, p_prev = p_prev, p
            if m == 0:
                out[:, l * l + l] = p
            else:
                out[:, l * l + l + m] = math.sqrt(2.0) * p * np.cos(m * ph)
                out[:, l * l + l - m] = math.sqrt(2.0) * p * np.sin(m * ph)
    return out


def directions_from_angles(theta: Sequence[float] | np.ndarray, phi: Sequence[float] | np.ndarray):
    """Unit vectors ``(n, 3)`` for polar ``theta`` (from +z) and azimuth ``phi`` (from +x)."""
    th = np.asarray(theta, dtype=np.float64).ravel()
    ph = np.asarray(phi, dtype=np.float64).ravel()
    st = np.sin(th)
    return np.stack([st * np.cos(ph), st * np.sin(ph), np.cos(th)], axis=1)


def sh_rotation(order: int, rotation: np.ndarray) -> np.ndarray:
    """``((L+1)^2, (L+1)^2)`` matrix ``M`` with ``r'(u) = r(R^T u)`` for ``c' = M c``.

    ``rotation`` ``R`` (3, 3) maps frame A to frame B; a radius function with coefficients
    ``c`` in A has coefficients ``M c`` in B. Real SH of degree ``l`` rotate among themselves,
    so ``M`` is the projection ``Y(S)^T W Y(S R)`` with a product quadrature that integrates
    degree-``2L`` polynomials exactly (exact up to rounding, block diagonal in ``l``).
    """
    order = _check_order(order)
    R = np.asarray(rotation, dtype=np.float64)
    if R.shape != (3, 3):
        raise ValueError(f"rotation must be (3, 3), got {R.shape}")
    S, YW = _rotation_quadrature(order)
    return YW @ real_sh(order, S @ R)


@functools.lru_cache(maxsize=8)
def _rotation_quadrature(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature nodes ``S`` and ``(Y(S) * w)^T`` for :func:`sh_rotation` (built once)."""
    from planners.sh.sampling import gauss_sphere_quadrature

    S, w = gauss_sphere_quadrature(order + 1, 2 * order + 1)
    YW = np.ascontiguousarray((real_sh(order, S) * w[:, None]).T)
    S.setflags(write=False)
    YW.setflags(write=False)
    return S, YW
