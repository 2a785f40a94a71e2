"""The local goal's numba loops give the numpy forms' numbers, bit for bit."""

import numpy as np
import pytest

from planners.mpc import step_kernels
from planners.mpc.constraints import box_exit_distance
from planners.mpc.local_goal import local_goal

pytestmark = pytest.mark.skipif(not step_kernels.available(), reason="numba missing")


def _both(fn, *args, **kw):
    saved = step_kernels._COMPILED
    try:
        step_kernels._COMPILED = True
        fast = fn(*args, **kw)
        step_kernels._COMPILED = False
        slow = fn(*args, **kw)
    finally:
        step_kernels._COMPILED = saved
    return fast, slow


def _directions(n=512, seed=0):
    u = np.random.default_rng(seed).normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    u[:4] = [[1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, 0]]  # axis-aligned and zero rows
    return u


@pytest.mark.parametrize(
    "position",
    [[0.0, 0.0, 1.0], [-3.0, 0.0, 1.0], [5.0, 2.0, 3.0], [np.nan, 0.0, 1.0], [0.0, np.inf, 1.0]],
)
def test_box_exit_kernel_is_the_numpy_rule(position):
    lo, hi = np.array([-1.0, -2.0, 0.2]), np.array([5.0, 2.0, 3.0])
    fast, slow = _both(box_exit_distance, np.array(position), _directions(), lo, hi)
    np.testing.assert_array_equal(fast, slow)  # NaN where numpy has NaN
    assert np.array_equal(np.signbit(fast), np.signbit(slow))  # even the sign of zeros


def test_box_exit_kernel_values():
    lo, hi = np.array([-1.0, -1.0, 0.0]), np.array([2.0, 2.0, 3.0])
    d = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0], [0, 0, -1.0]])
    np.testing.assert_array_equal(box_exit_distance([0.0, 0.0, 1.0], d, lo, hi), [2, 1, 2, 1])
    # A position beyond a side: the direction further out gets 0, the way back its exit.
    np.testing.assert_array_equal(box_exit_distance([3.0, 0.0, 1.0], d[:2], lo, hi), [0.0, 4.0])


@pytest.mark.parametrize("seed", range(5))
def test_local_goal_kernel_picks_the_numpy_ray(seed):
    rng = np.random.default_rng(seed)
    u = _directions(1024, seed)
    free = rng.uniform(0.0, 3.0, 1024)
    free[rng.integers(0, 1024, 20)] = free[0]  # ties
    goal = rng.normal(size=3) * 8.0
    fast, slow = _both(local_goal, np.zeros(3), goal, u, free, goal_free=0.5)
    np.testing.assert_array_equal(fast, slow)
    assert not np.array_equal(fast, goal)  # the goal was out of reach: a ray was chosen
    # A NaN free distance is what np.argmin picks (the first NaN).
    free[17] = np.nan
    fast, slow = _both(local_goal, np.zeros(3), goal, u, free, goal_free=0.5)
    np.testing.assert_array_equal(fast, slow)
    np.testing.assert_array_equal(fast, np.linalg.norm(goal) * u[17])
