"""Real SH basis: orthonormality, SciPy agreement, Cartesian == angular, CasADi == numpy."""

import math

import casadi as ca
import numpy as np
import pytest
import scipy.special as sp

from planners.sh import gauss_sphere_quadrature, real_sh, real_sh_angular, real_sh_casadi, sh_index
from planners.sh.basis import directions_from_angles


def _random_angles(n, seed=0):
    rng = np.random.default_rng(seed)
    return np.arccos(rng.uniform(-1.0, 1.0, n)), rng.uniform(-math.pi, math.pi, n)


def _scipy_real(order, theta, phi):
    """The documented convention built from scipy's complex Y (which has the CS phase)."""
    out = np.zeros((theta.size, (order + 1) ** 2))
    for l in range(order + 1):
        for m in range(-l, l + 1):
            y = sp.sph_harm_y(l, abs(m), theta, phi) * (-1.0) ** abs(m)
            if m == 0:
                out[:, sh_index(l, m)] = y.real
            elif m > 0:
                out[:, sh_index(l, m)] = math.sqrt(2.0) * y.real
            else:
                out[:, sh_index(l, m)] = math.sqrt(2.0) * y.imag
    return out


@pytest.mark.parametrize("order", [0, 1, 4, 8, 20])
def test_orthonormal_by_exact_quadrature(order):
    # Products Y_j Y_k have degree 2L: Gauss-Legendre with L+1 nodes x 2L+1 phis is exact.
    u, w = gauss_sphere_quadrature(order + 1, 2 * order + 1)
    Y = real_sh(order, u)
    gram = (Y * w[:, None]).T @ Y
    np.testing.assert_allclose(gram, np.eye((order + 1) ** 2), atol=1e-10)


@pytest.mark.parametrize("order", [4, 20])
def test_matches_scipy_real_combination(order):
    th, ph = _random_angles(300)
    Y = real_sh(order, directions_from_angles(th, ph))
    np.testing.assert_allclose(Y, _scipy_real(order, th, ph), atol=1e-12, rtol=0)


def test_degree_blocks_span_scipy_space():
    # Each degree block is an orthogonal transform of scipy's complex block.
    order = 6
    th, ph = _random_angles(400, seed=3)
    Y = real_sh(order, directions_from_angles(th, ph))
    for l in range(order + 1):
        block = Y[:, l * l : (l + 1) ** 2]
        ms = np.arange(-l, l + 1)
        ref = np.stack([sp.sph_harm_y(l, m, th, ph) for m in ms], axis=1)
        ref = np.concatenate([ref.real, ref.imag], axis=1)
        coef, *_ = np.linalg.lstsq(ref, block, rcond=None)
        np.testing.assert_allclose(ref @ coef, block, atol=1e-12)


def test_cartesian_equals_angular():
    th, ph = _random_angles(500, seed=1)
    np.testing.assert_allclose(
        real_sh(20, directions_from_angles(th, ph)), real_sh_angular(20, th, ph), atol=1e-12
    )


def test_poles_and_sign_convention():
    u = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    Y = real_sh(2, u)
    assert np.all(np.isfinite(Y))
    assert Y[0, 0] == pytest.approx(1.0 / math.sqrt(4.0 * math.pi))
    # No Condon-Shortley phase: Y_1^1 = +sqrt(3/4pi) x.
    assert Y[2, sh_index(1, 1)] == pytest.approx(math.sqrt(3.0 / (4.0 * math.pi)))
    assert Y[0, sh_index(1, 0)] == pytest.approx(math.sqrt(3.0 / (4.0 * math.pi)))


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_casadi_equals_numpy(sym):
    order = 6
    u = sym.sym("u", 3)
    f = ca.Function("f", [u], [real_sh_casadi(order, u)])
    th, ph = _random_angles(20, seed=2)
    dirs = directions_from_angles(th, ph)
    got = np.stack([np.asarray(f(d)).ravel() for d in dirs])
    np.testing.assert_allclose(got, real_sh(order, dirs), atol=1e-14)
    assert real_sh_casadi(order, u).shape == ((order + 1) ** 2, 1)


def test_rejects_bad_input():
    with pytest.raises(ValueError):
        real_sh(-1, np.zeros((1, 3)))
    with pytest.raises(ValueError):
        real_sh(2, np.zeros((3, 2)))
