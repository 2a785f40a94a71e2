"""The tracker's compiled per-cluster features and Kalman update equal the numpy paths."""

import numpy as np
import pytest

from planners.perception import track_kernels
from planners.perception.kalman import ConstantVelocityKF
from planners.perception.tracks import TrackerConfig, TrackerPart

pytestmark = pytest.mark.skipif(not track_kernels.compiled(), reason="numba kernels unavailable")


def _clusters(rng):
    out = []
    for _ in range(12):  # blobs of 2-60 points
        n = int(rng.integers(2, 60))
        out.append(rng.normal(rng.uniform(-5, 5, 3), rng.uniform(0.05, 0.6), (n, 3)))
    for angle in (0.0, 0.7, np.pi / 2):  # long flat walls, one axis-aligned
        t = rng.uniform(-1.5, 1.5, 40)
        u = np.array([np.cos(angle), np.sin(angle), 0.0])
        wall = np.array([2.0, -1.0, 1.0]) + t[:, None] * u + rng.normal(0, 0.01, (40, 3))
        out.append(wall)
    out.append(np.array([[1.0, 1.0, 1.0], [1.2, 1.0, 1.0]]))  # two points: never flat
    return out


@pytest.mark.parametrize("seed", range(5))
def test_cluster_features_equal_the_numpy_path(seed):
    rng = np.random.default_rng(seed)
    part = TrackerPart(TrackerConfig())
    clusters, p0 = _clusters(rng), rng.uniform(-1, 1, 3)
    cfg = part.config
    fast = track_kernels.cluster_features(
        clusters, p0, cfg.view_offset, cfg.view_offset_max, cfg.aperture_length, cfg.aperture_ratio
    )
    cents, shifts, exts, fars, flats, acrosses = fast
    for j, pts in enumerate(clusters):
        c, sh = part._centre(pts, p0)
        np.testing.assert_allclose(cents[j], c, rtol=0, atol=1e-12)
        assert shifts[j] == pytest.approx(sh, abs=1e-12)
        np.testing.assert_array_equal(exts[j], pts.max(axis=0) - pts.min(axis=0))
        assert fars[j] == pytest.approx(np.linalg.norm(pts - p0, axis=1).max(), abs=1e-12)
        across = part._aperture_axis(pts)
        assert flats[j] == (across is not None)
        if across is not None:  # the same axis up to its sign
            assert abs(float(acrosses[j] @ across)) == pytest.approx(1.0, abs=1e-9)
    assert flats[-4:-1].all() and not flats[-1]  # the walls are flat, the pair is not


def test_an_empty_scan_has_no_features():
    out = track_kernels.cluster_features([], np.zeros(3), 0.4, 0.25, 1.5, 3.0)
    assert [a.shape[0] for a in out] == [0] * 6


def test_compiled_kalman_update_equals_the_numpy_update(monkeypatch):
    rng = np.random.default_rng(7)
    z = np.cumsum(rng.normal(0, 0.1, (25, 3)), axis=0)
    stds = [0.05, np.array([0.05, 0.2, 0.6])]
    runs = []
    for compiled in (True, False):
        monkeypatch.setattr(track_kernels, "_COMPILED", compiled)
        kf = ConstantVelocityKF(z[0], 0.3, 1.5, 0.5)
        for k in range(1, 25):
            kf.predict(0.1)
            kf.update(z[k], stds[k % 2])
        runs.append((kf.x.copy(), kf.P.copy()))
    np.testing.assert_allclose(runs[0][0], runs[1][0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(runs[0][1], runs[1][1], rtol=1e-10, atol=1e-14)
    with pytest.raises(ValueError):  # a noise of the wrong shape is refused on both paths
        kf.update(z[0], np.ones(2))


def _scene(k):
    """Scan k (world, m): a blob moving at 0.6 m/s, a static blob and a 3 m flat wall."""
    g = np.random.default_rng(k)
    t = 0.1 * k
    moving = [3.0, 1.5 - 0.6 * t, 1.5] + g.uniform(-0.3, 0.3, (40, 3))
    static = [2.0, -2.0, 1.5] + g.uniform(-0.3, 0.3, (40, 3))
    s = np.linspace(-1.5, 1.5, 60)
    wall = np.stack([np.full(60, 4.5), s - 1.0, np.full(60, 1.2)], axis=1)
    return np.concatenate([moving, static, wall + g.normal(0, 0.01, wall.shape)])


def test_the_tracker_gives_the_same_tracks_on_both_paths(monkeypatch):
    from types import SimpleNamespace

    runs = []
    for compiled in (True, False):
        monkeypatch.setattr(track_kernels, "_COMPILED", compiled)
        part, out = TrackerPart(), []
        for k in range(30):
            drone = np.array([0.05 * k, 0.0, 1.5])  # flying past at 0.5 m/s
            pts = _scene(k)
            percept = SimpleNamespace(
                points=pts - drone,
                hits=np.ones(len(pts), bool),
                x0=np.concatenate([drone, [0.5, 0.0, 0.0]]),
                time=0.1 * k,
                interface=SimpleNamespace(decision_dt=0.1),
            )
            out.append(part(percept))
        runs.append(out)
    for fast, slow in zip(*runs, strict=True):
        assert [t.moving for t in fast.tracks] == [t.moving for t in slow.tracks]
        for a, b in zip(fast.tracks, slow.tracks, strict=True):
            np.testing.assert_allclose(a.centroid, b.centroid, atol=1e-9)
            np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-9)
            np.testing.assert_allclose(a.covariance, b.covariance, atol=1e-12)
            assert a.shift == pytest.approx(b.shift, abs=1e-12)
    final = runs[0][-1]
    assert sum(t.moving for t in final.tracks) == 1  # the blob, not the wall or the static one


def test_compiled_crop_equals_the_numpy_crop(monkeypatch):
    from types import SimpleNamespace

    rng = np.random.default_rng(11)
    pts = rng.uniform(-6, 6, (1024, 3))
    pts[::97] = np.nan  # unknown rays among the hits are dropped on both paths
    pts[5, 0] = np.nan
    hits = rng.random(1024) < 0.7
    percept = SimpleNamespace(points=pts, hits=hits, x0=np.array([1.0, -2.0, 0.5, 0, 0, 0]))
    part = TrackerPart()
    fast = part._world_cloud(percept)
    monkeypatch.setattr(track_kernels, "_COMPILED", False)
    slow = part._world_cloud(percept)
    assert fast.shape == slow.shape and fast.shape[0] > 100
    np.testing.assert_array_equal(fast, slow)
