"""The fit's fast paths give today's answers: hot-started DAQP and the numba erosion."""

import numpy as np
import pytest

from planners.sh import Backend, FitMethod, FitStatus, SHFreeSpace, fibonacci_sphere
from planners.sh.synthetic import lidar_pattern, random_clutter, raycast


def drifting_frames(n_frames=12, seed=3):
    """As benchmarks/sh_fit.py: a 1024-ray spinning pattern drifting 5 cm per frame."""
    rng = np.random.default_rng(seed)
    u = lidar_pattern(64, 16)
    clutter = random_clutter(rng, n_spheres=20, n_boxes=10, extent=4.0, min_clearance=0.8)
    frames = []
    for k in range(n_frames):
        shift = np.array([0.05 * k - 0.3, 0.0, 0.0])
        moved = type(clutter)(
            clutter.sphere_centres - shift,
            clutter.sphere_radii,
            clutter.box_lo - shift,
            clutter.box_hi - shift,
        )
        frames.append(raycast(moved, u, 8.0))
    return u, frames


def test_defaults_are_the_fast_paths_and_the_old_ones_stay_selectable():
    est = SHFreeSpace()
    assert est.method is FitMethod.HOT and est.erosion_backend is Backend.NUMBA
    assert SHFreeSpace(solver="piqp").method is FitMethod.WORKING_SET
    old = SHFreeSpace(method="working_set", erosion_backend="numpy")
    assert old.method is FitMethod.WORKING_SET and old.erosion_backend is Backend.NUMPY
    with pytest.raises(ValueError, match="needs solver 'daqp'"):
        SHFreeSpace(solver="piqp", method="hot")
    with pytest.raises(ValueError, match="fortran"):
        SHFreeSpace(erosion_backend="fortran")


def test_hot_fit_equals_full_qp_on_benchmark_frames():
    u, frames = drifting_frames()
    fits = {m: SHFreeSpace(method=m) for m in ("hot", "working_set", "full")}
    for est in fits.values():
        est.prepare(u)
    rows = 0
    for t in frames:
        got = {m: est.fit_directions(u, t) for m, est in fits.items()}
        ref = got["full"]
        assert ref.status is FitStatus.OK
        for m in ("hot", "working_set"):
            assert got[m].status is FitStatus.OK
            assert abs(got[m].objective - ref.objective) <= 1e-9 * ref.objective, m
        pre = fits["hot"].free_distances(u, t)
        rows += int(np.sum(pre.free < fits["hot"].cap - 1e-9))
        assert np.max(got["hot"].radius(pre.directions) - pre.free) <= 1e-9
    assert rows > 100  # the frames do constrain the fit


def test_hot_fit_survives_pattern_switches_and_infeasible_scans():
    u, frames = drifting_frames(n_frames=3)
    hot, full = SHFreeSpace(), SHFreeSpace(method="full")
    hot.prepare(u)
    odd = frames[1].copy()
    odd[::7] = np.nan  # unknown rays: a second pattern (the other slot)
    close = frames[2].copy()
    close[10] = 0.1  # an intrusion: INFEASIBLE, no QP
    for t in (frames[0], odd, frames[1], close, odd, frames[2]):
        a, b = hot.fit_directions(u, t), full.fit_directions(u, t)
        assert a.status is b.status
        if np.isfinite(b.objective):
            assert abs(a.objective - b.objective) <= 1e-9 * b.objective


@pytest.mark.parametrize("dist", [0.05, 0.25, 0.35, 0.6, 2.0])
def test_numba_erosion_equals_numpy(dist):
    rng = np.random.default_rng(int(dist * 100))
    u = fibonacci_sphere(700) @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    t = np.full(u.shape[0], 8.0)
    near = rng.random(u.shape[0]) < 0.2
    t[near] = dist * (1.0 + rng.random(near.sum()))  # wide and narrow cones, some inside
    t[rng.random(u.shape[0]) < 0.3] = rng.uniform(0.3, 5.0)
    a = SHFreeSpace(erosion_backend="numpy")
    b = SHFreeSpace(erosion_backend="numba")
    for est in (a, b):
        est.prepare(u)
    pa, pb = a.free_distances(u, t), b.free_distances(u, t)
    assert b._compiled_erosion() and b.tables.main.ray_table is not None
    np.testing.assert_allclose(pb.free, pa.free, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pb.sphere_upper, pa.sphere_upper, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(pb.blocked, pa.blocked)


def test_hot_fit_falls_back_exactly_when_daqp_cannot_set_up():
    # Free distance 0 on more rays than coefficients (lo == hi on each): DAQP's workspace
    # takes them as an overdetermined set of equalities (setup exit -6); the fit must
    # still return the full QP's answer, through the working set.
    from planners.sh import real_sh
    from planners.sh.fit import SphereLSQ

    u = fibonacci_sphere(400)
    C = real_sh(4, u)
    d = np.full(400, 2.0)
    d[np.argsort(u[:, 0])[-60:]] = 0.0  # a cap of 60 rays pinned at 0
    hot = SphereLSQ(4, 1000, 4.0, 16.8, method=FitMethod.HOT)
    full = SphereLSQ(4, 1000, 4.0, 16.8, method=FitMethod.FULL)
    x_hot, _ = hot.solve(C, d)
    x_full, _ = full.solve(C, d)
    assert x_hot is not None and x_full is not None
    assert abs(hot.objective(x_hot) - full.objective(x_full)) <= 1e-9 * full.objective(x_full)
    assert np.max(np.abs(C @ x_hot)[d == 0.0]) <= 1e-8


def test_numba_sh_basis_is_bit_identical_to_numpy():
    from planners.sh import basis, basis_kernels

    assert basis_kernels.available()
    rng = np.random.default_rng(0)
    for order in (0, 1, 4, 9):
        for n in (0, 1, 45, 1024):
            u = rng.normal(size=(n, 3))
            u[: n // 2] /= np.linalg.norm(u[: n // 2], axis=1, keepdims=True)
            if n > 3:
                u[:3] = [[0.0, 0.0, 1.0], [-0.0, 0.0, -1.0], [np.nan, 0.0, 0.0]]
            fast, ref = basis.real_sh(order, u), basis.real_sh_numpy(order, u)
            assert fast.shape == ref.shape == (n, (order + 1) ** 2)
            assert np.array_equal(fast, ref, equal_nan=True), (order, n)
            assert np.array_equal(np.signbit(fast), np.signbit(ref))


def test_prepared_pattern_fast_path_gives_the_checked_paths_answers():
    u, frames = drifting_frames(n_frames=4)
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    fast, ref = SHFreeSpace(), SHFreeSpace()
    raw = fast.prepare(u)
    ref.prepare(u)
    assert not raw.flags.writeable and np.array_equal(raw, u)
    bad = frames[1].copy()
    bad[[3, 70]] = np.nan  # unknown rays: the fast path hands over to the checked one
    for t in [*frames, bad]:
        a = fast.fit_directions(raw, t, rot)  # the prepared array: fast path
        b = ref.fit_directions(u.copy(), t, rot)  # another array: the checked path
        assert a.status is b.status and a.n_invalid == b.n_invalid
        assert np.array_equal(a.coefficients, b.coefficients)
        assert np.array_equal(a.scan.directions, b.scan.directions)
        assert np.array_equal(a.scan.free, b.scan.free)
        a.scan.directions[:] = 0.0  # the result owns its arrays: the tables are untouched
    assert np.array_equal(
        fast.tables.raw_pattern.index.directions, ref.tables.main.index.directions
    )
