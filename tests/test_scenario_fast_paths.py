"""The scenario generators' fast paths give the answers of the plain code they replace.

`sequential_accept` (numba) against its numpy reference, `geometry.path_box` against the
sampled path, and `_finish`'s vectorised guarantee check against the per-obstacle loop,
on inputs built to sit near the decision thresholds.
"""

import numpy as np
import pytest

from sh_gym.scenarios import geometry
from sh_gym.scenarios._accept import _KERNEL, sequential_accept, sequential_accept_numpy
from sh_gym.scenarios.builtin import (
    CLEARANCE,
    _guarantees_hold,
    _raise_first_violation,
    _Retry,
    _row_norm,
)
from sh_gym.scenarios.types import Box, Cylinder, Motion, PathKind, Sphere


def test_the_spacing_kernel_compiles():
    assert _KERNEL.available(), _KERNEL.error


@pytest.mark.parametrize("dim", [2, 3])
def test_spacing_kernel_keeps_what_the_numpy_reference_keeps(dim):
    rng = np.random.default_rng(5)
    for trial in range(150):
        m = int(rng.integers(0, 300))
        c = rng.uniform(-3.0, 3.0, (m, dim))
        r = rng.uniform(0.0, 0.4, m)
        gap = float(rng.choice([0.0, 0.3, 0.6]))
        n_max = int(rng.integers(0, 40))
        got = sequential_accept(c, r, gap, n_max)
        want = sequential_accept_numpy(c, r, gap, n_max)
        assert got.tolist() == want, trial


def test_spacing_kernel_agrees_at_exact_ties():
    # candidates exactly `gap` apart (accepted: the test is d < gap) and one ulp closer
    gap = 0.6
    base = np.array([[0.0, 0.0], [1.0, 0.0]])
    r = np.array([0.2, 0.2])
    d = np.linalg.norm(base[1] - base[0]) - r[0] - r[1]
    for x in (1.0, np.nextafter(1.0, 0.0), np.nextafter(1.0, 2.0), 1.0 - (d - gap)):
        c = np.array([[0.0, 0.0], [x, 0.0]])
        assert sequential_accept(c, r, gap, 5).tolist() == sequential_accept_numpy(c, r, gap, 5)


@pytest.mark.parametrize("d", [1, 2, 3, 7])
def test_row_norm_is_linalg_norm_bit_for_bit(d):
    a = np.random.default_rng(d).normal(size=(5000, d)) * 10.0 ** np.arange(-3, 4, 7 / d)[:d]
    assert np.array_equal(_row_norm(a), np.linalg.norm(a, axis=1))


def test_spacing_rejects_malformed_input():
    with pytest.raises(ValueError, match="radii"):
        sequential_accept(np.zeros((3, 2)), np.zeros(2), 0.5, 3)


def _movers(rng):
    for kind in PathKind:
        for _ in range(20):
            v = rng.normal(size=3) * rng.uniform(0.0, 2.0)
            yield Sphere((0.0, 0.0, 0.0), 0.3, motion=Motion(tuple(v), kind, rng.uniform(0.1, 3)))
    yield Sphere((0.0, 0.0, 0.0), 0.3, motion=Motion((0.0, 0.0, 0.0), PathKind.BOUNCE, 1.0))
    yield Sphere((0.0, 0.0, 0.0), 0.3)


def test_path_box_contains_every_sampled_offset_and_is_tight():
    for ob in _movers(np.random.default_rng(1)):
        off = geometry.path_offsets(ob)
        lo, hi = geometry.path_box(ob)
        assert np.all(off >= lo - 1e-12) and np.all(off <= hi + 1e-12)
        np.testing.assert_allclose(off.min(axis=0), lo, atol=1e-12)
        np.testing.assert_allclose(off.max(axis=0), hi, atol=1e-12)


def _verdict_slow(obs, pts, b_lo, b_hi, checked):
    try:
        _raise_first_violation(obs, pts, b_lo, b_hi, checked)
    except _Retry:
        return False
    except AssertionError:  # it found nothing
        return True
    raise AssertionError("unreachable")


def _random_obstacle(rng, pts):
    """An obstacle placed about CLEARANCE from start or goal (either side of it)."""
    anchor = pts[int(rng.integers(2))]
    kind = int(rng.integers(4))
    size = float(rng.uniform(0.1, 0.6))
    d = CLEARANCE + size * float(rng.uniform(0.8, 2.5)) + float(rng.normal(0, 0.05))
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    c = tuple(float(v) for v in anchor + d * u)
    motion = None
    if rng.random() < 0.5:
        v = (0.0, float(rng.uniform(-0.3, 0.3)), 0.0)
        motion = Motion(v, PathKind.BOUNCE if rng.random() < 0.9 else PathKind.LINEAR, 0.3)
    if kind == 0:
        return Sphere(c, size, motion=motion)
    if kind == 1:
        return Box(c, (size, size / 2, size), yaw=float(rng.uniform(-3, 3)), motion=motion)
    return Cylinder(c, size, float(rng.uniform(0.5, 2.0)), motion=motion)


def test_vectorised_guarantees_give_the_per_obstacle_verdict():
    rng = np.random.default_rng(11)
    pts = np.array([[0.0, 0.0, 1.5], [6.0, 0.0, 1.5]])
    b_lo, b_hi = np.array([-3.0, -3.0, 0.0]), np.array([9.0, 3.0, 4.0])
    verdicts = []
    for _ in range(400):
        obs = [_random_obstacle(rng, pts) for _ in range(int(rng.integers(1, 4)))]
        for checked in (slice(0, 2), slice(0, 3)):
            fast = _guarantees_hold(obs, pts, b_lo, b_hi, checked)
            assert fast == _verdict_slow(obs, pts, b_lo, b_hi, checked)
            verdicts.append(fast)
    assert 0.2 < np.mean(verdicts) < 0.8  # both outcomes well represented


def test_cached_parameters_keep_validation_and_types():
    from sh_gym.scenarios import make_scenario
    from sh_gym.scenarios.types import ScenarioError

    a = make_scenario("NarrowGap", 0, gap_width=1)
    with pytest.raises(ScenarioError, match="gap_width"):
        make_scenario("NarrowGap", 0, gap_width=True)  # == 1, but not a number here
    with pytest.raises(ScenarioError, match="gap_width"):
        make_scenario("NarrowGap", 0, gap_width=-1.0)
    b = make_scenario("NarrowGap", 0, gap_width=1.0)
    assert a == b and a.metadata == b.metadata
    assert a.metadata["params"] is not b.metadata["params"]  # a fresh dict per spec
    a.metadata["params"]["gap_width"] = 5.0
    assert make_scenario("NarrowGap", 0, gap_width=1).metadata["params"]["gap_width"] == 1.0
