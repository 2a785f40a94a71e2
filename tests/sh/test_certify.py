"""Certificate on random clutter: the margin reduces the violation; the default is near-safe."""

import numpy as np

from planners.sh import SHFreeSpace, fibonacci_sphere
from planners.sh.certify import certify
from planners.sh.synthetic import random_clutter, raycast, surface_samples

# Stated tolerance for the default on these clouds (1500 rays, ~5 deg spacing): thin features
# hiding entirely between rays cannot be seen; see benchmarks/sh_certificate.py.
DEFAULT_TOL = 0.02


def test_certificate_with_and_without_margin():
    rng = np.random.default_rng(11)
    u0 = fibonacci_sphere(1500)
    with_m, without, vol_m, vol = [], [], [], []
    est_m, est = SHFreeSpace(), SHFreeSpace(angular_margin=False)
    for _ in range(3):
        clutter = random_clutter(rng, n_spheres=8, n_boxes=4, extent=3.5, min_clearance=0.6)
        u = u0 @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
        t = raycast(clutter, u, 8.0)
        dense = surface_samples(clutter, rng, spacing=0.05)
        a, b = est_m.fit_directions(u, t), est.fit_directions(u, t)
        with_m.append(certify(a, dense, 0.2, n_directions=8000).worst_violation)
        without.append(certify(b, dense, 0.2, n_directions=8000).worst_violation)
        vol_m.append(a.volume())
        vol.append(b.volume())
    assert max(with_m) <= DEFAULT_TOL
    assert np.mean(with_m) < np.mean(without)
    assert max(without) > 0.0  # without the margin the regions do reach into obstacles
    assert np.mean(vol_m) < np.mean(vol)  # and the margin costs free volume


def test_certificate_exact_sphere():
    # Region = sphere of 1 m, one obstacle point at 1.3 m, agent 0.2 m: clearance 0.1 m.
    from planners.sh import SHRegion
    from planners.sh.region import FitStatus

    reg = SHRegion.sphere(4, 1.0, FitStatus.OK)
    c = certify(reg, np.array([[1.3, 0.0, 0.0]]), 0.2, n_directions=20000)
    assert abs(c.worst_violation + 0.1) < 2e-3 and c.safe
    c = certify(reg, np.array([[1.1, 0.0, 0.0]]), 0.2, n_directions=20000)
    assert abs(c.worst_violation - 0.1) < 2e-3 and not c.safe
    assert c.worst_direction[0] > 0.99
