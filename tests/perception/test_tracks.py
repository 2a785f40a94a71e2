"""Lidar tracks without a simulator: the Kalman filter against least squares, the clustering
against scikit-learn's DBSCAN, the tracker on synthetic moving and static blobs, and the
time-indexed track constraint (CasADi against numpy, inside/outside the predicted shape)."""

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from planners.config import build_config
from planners.mpc.track_constraint import TrackConstraint, track_clearance
from planners.perception.kalman import ConstantVelocityKF
from planners.perception.tracks import Track, TrackerConfig, TrackerPart, TrackSet, cluster_cloud
from planners.sh_mpc import SHMPCConfig


def test_filter_with_no_process_noise_is_the_least_squares_line():
    rng = np.random.default_rng(0)
    t = np.arange(30) * 0.1
    p0, v = np.array([1.0, -2.0, 0.5]), np.array([0.7, -0.3, 0.1])
    z = p0 + t[:, None] * v + rng.normal(0, 0.05, (30, 3))
    kf = ConstantVelocityKF(z[0], 1e4, 1e4, 1e-9)
    kf.update(z[0], 0.05)
    for k in range(1, 30):
        kf.predict(0.1)
        kf.update(z[k], 0.05)
    for axis in range(3):
        slope, intercept = np.polyfit(t, z[:, axis], 1)
        assert kf.velocity[axis] == pytest.approx(slope, abs=1e-4)
        assert kf.position[axis] == pytest.approx(intercept + slope * t[-1], abs=1e-4)
    assert np.allclose(kf.P, kf.P.T) and np.all(np.linalg.eigvalsh(kf.P) > 0)


def test_filter_with_noise_per_axis_is_three_filters_of_their_own():
    # the axes are independent: a filter with noise (0.05, 0.2, 0.6) m is, on each axis,
    # the isotropic filter with that axis's noise
    rng = np.random.default_rng(3)
    stds = np.array([0.05, 0.2, 0.6])
    z = np.cumsum(rng.normal(0, 0.1, (20, 3)), axis=0)
    per_axis = ConstantVelocityKF(z[0], 0.3, 1.5, 0.5)
    single = [ConstantVelocityKF(z[0], 0.3, 1.5, 0.5) for _ in range(3)]
    for k in range(1, 20):
        for kf, std in zip([per_axis, *single], [stds, *stds], strict=True):
            kf.predict(0.1)
            kf.update(z[k], std)
    for axis, kf in enumerate(single):
        idx = [axis, axis + 3]
        np.testing.assert_allclose(per_axis.x[idx], kf.x[idx], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(per_axis.P[np.ix_(idx, idx)], kf.P[np.ix_(idx, idx)], rtol=1e-10)
    assert abs(per_axis.P[0, 1]) < 1e-15  # no coupling between axes


def test_filter_rejects_bad_input():
    with pytest.raises(ValueError, match="pos_std"):
        ConstantVelocityKF([0, 0, 0], 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="position"):
        ConstantVelocityKF([0, np.nan, 0], 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="dt"):
        ConstantVelocityKF([0, 0, 0], 1.0, 1.0, 1.0).predict(-0.1)


@pytest.mark.parametrize("min_samples", [2, 3])
def test_clusters_are_scikit_learns_dbscan(min_samples):
    from sklearn.cluster import DBSCAN

    rng = np.random.default_rng(1)
    for _ in range(5):
        pts = np.concatenate([rng.normal(c, 0.2, (30, 3)) for c in rng.uniform(-4, 4, (5, 3))])
        pts = np.concatenate([pts, rng.uniform(-6, 6, (20, 3))])
        ours = cluster_cloud(pts, 0.5, min_samples)
        labels = DBSCAN(eps=0.5, min_samples=min_samples).fit_predict(pts)
        theirs = [pts[labels == k] for k in range(labels.max() + 1)]
        key = lambda c: tuple(np.round(np.sort(c[:, 0]), 9))  # noqa: E731
        assert sorted(map(key, ours)) == sorted(map(key, theirs))


def test_compiled_components_give_scipys_clusters_in_the_same_order():
    rng = np.random.default_rng(7)
    for _ in range(20):
        blobs = [
            rng.normal(c, 0.25, (int(rng.integers(1, 40)), 3)) for c in rng.uniform(-5, 5, (8, 3))
        ]
        pts = np.concatenate(blobs + [rng.uniform(-6, 6, (30, 3))])
        pts = pts[rng.permutation(len(pts))]
        fast = cluster_cloud(pts, 0.5, 2, backend="numba")
        slow = cluster_cloud(pts, 0.5, 2, backend="scipy")
        assert len(fast) == len(slow) > 0
        for a, b in zip(fast, slow, strict=True):
            np.testing.assert_array_equal(a, b)  # same points, same order: bit-identical
    assert cluster_cloud(rng.uniform(-6, 6, (3, 3)) * 100, 0.5, 2, backend="numba") == []
    with pytest.raises(ValueError, match="backend"):
        cluster_cloud(pts, 0.5, 2, backend="sklearn")


def _blob(centre, n=40, size=0.3, seed=0):
    g = np.random.default_rng(seed)
    return np.asarray(centre, dtype=float) + g.uniform(-size, size, (n, 3))


def _percept(points_world, drone, vel, t):
    rel = points_world - drone
    return SimpleNamespace(
        points=rel,
        hits=np.ones(len(rel), bool),
        x0=np.concatenate([drone, vel]),
        time=t,
        interface=SimpleNamespace(decision_dt=0.1),
    )


def test_tracker_finds_the_moving_blob_and_keeps_the_static_one_static():
    part = TrackerPart()
    drone = np.array([0.0, 0.0, 1.5])
    v_true = np.array([0.0, -0.6, 0.0])
    for k in range(30):
        t = 0.1 * k
        moving = _blob([3.0, 1.5, 1.5] + v_true * t, seed=k)
        static = _blob([2.0, -2.0, 1.5], seed=100 + k)
        out = part(_percept(np.concatenate([moving, static]), drone, np.zeros(3), t))
    assert isinstance(out, TrackSet) and len(out.tracks) == 2
    mov = out.moving()
    assert len(mov) == 1
    assert np.linalg.norm(mov[0].velocity[:2] - v_true[:2]) < 0.15
    assert mov[0].age == 30
    part.reset()
    assert part(_percept(_blob([2.0, -2.0, 1.5]), drone, np.zeros(3), 0.0)).tracks[0].age == 1


def _scans_until_moving(part, start, v, drone=(0.0, 0.0, 1.5)):
    drone = np.asarray(drone, dtype=float)
    for k in range(40):
        blob = _blob(np.asarray(start, dtype=float) + np.asarray(v, dtype=float) * 0.1 * k, seed=k)
        if part(_percept(blob, drone, np.zeros(3), 0.1 * k)).moving():
            return k
    return None


def test_a_near_obstacle_closing_in_is_moving_sooner_than_a_receding_one():
    # the same speed, 2 m from the drone: closing (urgent) against receding (3 passes)
    closing = _scans_until_moving(TrackerPart(), [2.0, 0.0, 1.5], [-1.0, 0.0, 0.0])
    receding = _scans_until_moving(TrackerPart(), [1.6, 0.0, 1.5], [1.0, 0.0, 0.0])
    assert closing is not None and receding is not None
    assert receding - closing == 2  # confirm_scans - 1 scans earlier
    off = TrackerPart(TrackerConfig(urgent_range=0.0))
    assert _scans_until_moving(off, [2.0, 0.0, 1.5], [-1.0, 0.0, 0.0]) == closing + 2


def test_bad_tracker_settings_name_the_field():
    with pytest.raises(ValueError, match="tracks.source"):
        build_config(SHMPCConfig, {"tracks.source": "radar"})
    with pytest.raises(ValueError, match="tracks.eps"):
        TrackerConfig(eps=0.0)
    with pytest.raises(ValueError, match="tracks.confirm_scans"):
        TrackerConfig(confirm_scans=0)


def _track(c, v, ext=(0.4, 0.4, 0.4), sd=0.0):
    cov = np.diag([sd**2] * 3 + [sd**2] * 3)
    return Track(0, np.array(c, float), np.array(ext, float), np.array(v, float), cov, 5, 0, True)


def test_track_constraint_matches_numpy_and_separates_inside_from_outside():
    con = TrackConstraint(2, 0.2, margin=0.1, kappa=2.0)
    times = np.array([0.0, 0.5, 1.0, 1.5])
    pos = ca.SX.sym("p", 3, len(times))
    th = ca.SX.sym("th", con.n_parameters)
    block = con.build(pos, times, th)
    f = ca.Function("g", [pos, th], [block.expr])
    tr = _track([2.0, 0.0, 1.5], [-1.0, 0.0, 0.0], sd=0.05)
    ctx = SimpleNamespace(parts={"tracks": TrackSet((tr,), 0.0)}, x0=np.zeros(6))
    theta = con.numeric_parameters(ctx)
    # samples at the track's predicted centre at each time: inside; 2 m aside: outside
    inside = np.array([tr.predict(t) for t in times])
    g_in = np.asarray(f(inside.T, theta)).ravel()
    assert np.all(g_in[:4] < 0) and np.all(g_in[4:] == 0)  # slot 2 unused: 0 >= 0
    aside = inside + [0.0, 2.0, 0.0]
    g_out = np.asarray(f(aside.T, theta)).ravel()
    assert np.all(g_out[:4] > 0)
    np.testing.assert_allclose(g_out[:4], con.clearance([tr], aside, times)[0], rtol=1e-9)
    # on the surface at t = 0: the radius is r_xy + agent radius + margin + kappa * sigma
    a = tr.radius_xy + 0.3 + 2.0 * 0.05
    surface = np.array([[2.0, a, 1.5]])
    assert con.clearance([tr], surface, np.zeros(1))[0, 0] == pytest.approx(0.0, abs=1e-6)
    assert track_clearance(4.0, 0.0, 1.0, 1.0) == pytest.approx(1.0)


def test_escape_scores_prefer_stepping_out_of_a_tracks_path():
    from planners.mpc.track_escape import best_direction, predicted_scores, qualified

    con = TrackConstraint(1, 0.2, margin=0.1, kappa=2.0)
    tr = _track([1.5, 0.0, 1.5], [-1.0, 0.0, 0.0], ext=(0.4, 0.4, 3.0))
    dirs = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0]])
    p0 = np.array([0.0, 0.0, 1.5])
    s = predicted_scores(con, [tr], p0, dirs, speed=1.3)
    assert s[0] < 0 and s[2] > 0 and s[3] > 0  # into it: hit; sideways: clear
    assert list(qualified(s)) == [False, s[1] >= 0, True, True]
    free = np.array([5.0, 0.1, 0.1, 5.0])  # -x and +y blocked by static structure
    assert best_direction(s, dirs, free, None, min_free=0.3).tolist() == [0, -1.0, 0]
    assert np.all(np.isinf(predicted_scores(con, [], p0, dirs, 1.3)))


def test_relaxed_margin_puts_a_drone_inside_a_track_just_outside_it():
    con = TrackConstraint(1, 0.2, margin=0.1, kappa=2.0, relax=True)
    tr = _track([1.0, 0.0, 1.5], [-0.5, 0.0, 0.0], sd=0.05)
    # the drone at (0.6, 0, 1.5): 0.4 m from the centre, inside r_xy + 0.3 + 0.1 = 0.68 m
    inside = SimpleNamespace(parts={"tracks": TrackSet((tr,), 0.0)}, x0=[0.6, 0, 1.5, 0, 0, 0])
    lam = con.numeric_parameters(inside)[11]
    assert 0.0 < lam < 1.0
    margin = 0.3 + 2.0 * 0.05
    a = tr.radius_xy + lam * margin
    assert 0.4 / a == pytest.approx(1.05, rel=1e-6)  # at RELAX_AT, just outside
    far = SimpleNamespace(parts={"tracks": TrackSet((tr,), 0.0)}, x0=[-1.0, 0, 1.5, 0, 0, 0])
    assert con.numeric_parameters(far)[11] == 1.0
    # inside the seen body itself: no margin left
    body = SimpleNamespace(parts={"tracks": TrackSet((tr,), 0.0)}, x0=[1.0, 0.1, 1.5, 0, 0, 0])
    assert con.numeric_parameters(body)[11] == 0.0
    # off by default
    plain = TrackConstraint(1, 0.2, margin=0.1, kappa=2.0)
    assert plain.numeric_parameters(inside)[11] == 1.0


def _near_side_of_sphere(centre, radius, viewer, n=400, seed=0):
    """Points on the half of a sphere that faces `viewer` (what a lidar sees)."""
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    facing = u @ (np.asarray(viewer, float) - np.asarray(centre, float)) > 0
    return np.asarray(centre, float) + radius * u[facing]


def test_view_shift_moves_the_measurement_to_a_round_objects_centre():
    part = TrackerPart()
    centre = np.array([3.0, 1.0, 1.5])
    drones = [np.array([0.0, 0.0, 1.5]), np.array([3.0, -2.0, 1.5])]  # in front, beside
    for drone in drones:
        pts = _near_side_of_sphere(centre, 0.4, drone)
        measured, shift = part._centre(pts, drone)
        raw = pts.mean(axis=0)
        # the raw centroid sits ~0.2-0.27 m in front of the centre; the shifted one within 0.1
        assert np.linalg.norm(raw[:2] - centre[:2]) > 0.15
        assert np.linalg.norm(measured[:2] - centre[:2]) < 0.1
        assert 0.0 < shift <= part.config.view_offset_max
    # a wall seen face-on: 3 m wide, but its centre stays within the cap of its face
    wall = np.stack(np.meshgrid([3.0], np.linspace(-1.5, 1.5, 31), np.linspace(0.5, 2.5, 11)))
    wall = wall.reshape(3, -1).T
    measured, shift = part._centre(wall, drones[0])
    assert shift == part.config.view_offset_max
    assert measured[0] == pytest.approx(3.0 + shift)
    off = TrackerPart(TrackerConfig(view_offset=0.0))
    np.testing.assert_allclose(off._centre(wall, drones[0])[0], wall.mean(axis=0))


def _flight_inside(x0, u, model, dirs, free, periods=9):
    """Whether the closed loop from x0, commanded u (m/s) one period then braking, stays
    within the free distance of the ray nearest each predicted position's bearing."""
    a, b = model
    x = a @ x0 + b @ u
    for _ in range(periods):
        q = x[0:3] - x0[0:3]
        r = np.linalg.norm(q)
        if r > 1e-6 and r > free[np.argmax(dirs @ (q / r))]:
            return False
        x = a @ x
    return True


def test_tracks_escape_keeps_a_sliding_drone_out_of_the_wall_it_slides_towards():
    from planners.mpc.model import transition
    from planners.mpc.track_escape import best_direction, static_safe_direction

    # a ring of 72 horizontal rays; a wall 0.4 m away (eroded free distance) on the +y side
    ang = np.radians(np.arange(0, 360, 5))
    dirs = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
    free = np.minimum(np.where(dirs[:, 1] > 0.1, 0.4 / np.maximum(dirs[:, 1], 1e-9), 4.0), 4.0)
    scores = -np.abs(ang - np.radians(20))  # the tracks prefer 20 degrees (+x, a little +y)
    model = transition(1.0, 0.3, 0.1)  # the closed loop of tests/mpc/test_planner.interface
    sliding = np.array([0.0, 0.0, 1.5, 0.0, 1.5, 0.0])  # 1.5 m/s towards the wall
    old = best_direction(scores, dirs, free, None, min_free=0.52)
    new = static_safe_direction(scores, dirs, free, None, 0.52, sliding, 1.3, model)
    assert np.degrees(np.arctan2(old[1], old[0])) == pytest.approx(20.0)
    assert not _flight_inside(sliding, 1.3 * old, model, dirs, free)  # the old pick hits it
    assert new is not None and new[1] < 0  # the new one turns back from the wall
    assert _flight_inside(sliding, 1.3 * new, model, dirs, free)
    # at rest, the preferred direction is safe and is kept
    at_rest = np.concatenate([sliding[0:3], np.zeros(3)])
    kept = static_safe_direction(scores, dirs, free, None, 0.52, at_rest, 1.3, model)
    np.testing.assert_array_equal(kept, old)
