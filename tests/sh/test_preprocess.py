"""Erosion: geometric == brute force; radial grazes a wall at grazing incidence, geometric not."""

import numpy as np

from planners.sh import SHFreeSpace, erode_geometric, erode_radial, fibonacci_sphere
from planners.sh.certify import certify
from planners.sh.preprocess import angular_margin
from planners.sh.sampling import angular_spacing
from planners.sh.synthetic import lidar_pattern


def _brute(query, dirs, ranges, r, cap):
    p = dirs * ranges[:, None]
    along = query @ p.T
    p2 = np.sum(p * p, axis=1)
    disc = r * r - (p2[None, :] - along**2)
    # A ball the origin is inside blocks every ray (behind it too); others only rays ahead.
    ahead = (along > 0) | (p2 <= r * r)[None, :]
    t = np.where((disc >= 0) & ahead, along - np.sqrt(np.maximum(disc, 0)), np.inf)
    return np.minimum(t.min(axis=1), cap)


def test_geometric_matches_brute_force():
    rng = np.random.default_rng(0)
    q = fibonacci_sphere(700)
    dirs = fibonacci_sphere(500) @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    ranges = rng.uniform(0.4, 6.0, 500)
    got = erode_geometric(q, dirs, ranges, 0.25, 4.0)
    np.testing.assert_allclose(got, _brute(q, dirs, ranges, 0.25, 4.0), atol=1e-12)


def test_geometric_matches_brute_force_with_hits_near_and_inside_the_agent():
    # Hits within ~1.4 r take the dense path, hits within r give negative distances.
    rng = np.random.default_rng(3)
    q = fibonacci_sphere(600)
    dirs = fibonacci_sphere(400) @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
    r = 0.25
    ranges = np.concatenate([rng.uniform(0.05, 0.4, 200), rng.uniform(0.4, 5.0, 200)])
    got = erode_geometric(q, dirs, ranges, r, 4.0)
    np.testing.assert_allclose(got, _brute(q, dirs, ranges, r, 4.0), atol=1e-12)
    assert got.max() < 0  # some hit is inside the agent's ball: every ray starts blocked


def _wall_scan(y_wall=0.6, n_az=360):
    """A planar lidar ring (z = 0) and an infinite wall y = y_wall, seen at grazing angles."""
    u = lidar_pattern(n_azimuth=n_az, n_elevation=1, fov_deg=0.0)
    with np.errstate(divide="ignore"):
        t = np.where(u[:, 1] > 1e-9, y_wall / u[:, 1], 10.0)
    return u, np.minimum(t, 10.0)


def test_radial_erosion_grazes_wall_geometric_does_not():
    r, cap, y_wall = 0.3, 4.0, 0.6
    u, t = _wall_scan(y_wall)
    radial = erode_radial(t, r, cap)
    geo = erode_geometric(u, u, t, r, cap)
    # The centre at f(u) u must stay r away from the wall: y <= y_wall - r.
    y_radial = radial * u[:, 1]
    y_geo = geo * u[:, 1]
    assert y_radial.max() > y_wall - r + 0.2  # radial lets the centre reach within 0.1 m
    # Geometric is off only by the gaps between the wall's samples (1 deg rays, grazing).
    assert y_geo.max() <= y_wall - r + 0.025
    assert np.all(geo <= radial + 1e-12)
    # The angular-resolution margin shrinks that residue further.
    geo_m = angular_margin(geo, angular_spacing(u, k=1))
    assert (geo_m * u[:, 1]).max() < y_geo.max()


def test_certificate_sees_radial_graze():
    # End to end on a wall: the radial fit violates the wall's clearance, the geometric fit
    # (with margin) does not, and the certificate reports it.
    r, y_wall = 0.3, 0.8
    rng = np.random.default_rng(1)
    u = fibonacci_sphere(1500)
    with np.errstate(divide="ignore"):
        t = np.where(u[:, 1] > 1e-9, y_wall / u[:, 1], 10.0)
    t = np.minimum(t, 10.0)
    wall = np.stack(
        [rng.uniform(-6, 6, 60000), np.full(60000, y_wall), rng.uniform(-6, 6, 60000)], axis=1
    )
    radial = SHFreeSpace(agent_radius=r, erosion="radial", angular_margin=False)
    geo = SHFreeSpace(agent_radius=r)
    c_rad = certify(radial.fit_directions(u, t), wall, r, n_directions=8000)
    c_geo = certify(geo.fit_directions(u, t), wall, r, n_directions=8000)
    assert c_rad.worst_violation > 0.05 and not c_rad.safe
    assert c_geo.worst_violation <= 0.0 and c_geo.safe
