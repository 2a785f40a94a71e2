"""Margin study: how far SH regions reach into inflated obstacles, with and without the margin.

Random clutter (spheres + boxes, at least 0.6 m from the agent), a 1500-ray near-uniform lidar
(about 5.2 deg spacing, randomly rotated), r_agent = 0.2 m, R = 4.2 m, L = 4. Each region is
certified against a dense surface cloud (3 cm spacing) on 20000 directions. Prints a markdown
table: worst radial violation (m, max and median over clouds), mean fraction of violating
directions, mean region volume (m^3) and its cost relative to geometric erosion without margin.

    .venv/bin/python benchmarks/sh_certificate.py [n_clouds]
"""

from __future__ import annotations

import sys

import numpy as np

from planners.sh import SHFreeSpace, fibonacci_sphere
from planners.sh.certify import certify
from planners.sh.synthetic import random_clutter, raycast, surface_samples

CONFIGS = {
    "radial (paper), no margin": dict(erosion="radial", angular_margin=False),
    "geometric, no margin": dict(angular_margin=False),
    "geometric, margin x0.5": dict(margin_scale=0.5),
    "geometric, margin x1": dict(margin_scale=1.0),
    "geometric, margin x2 (default)": dict(),
    "geometric, margin x2, no sphere-point erosion": dict(erode_sphere_points=False),
}


def main(n_clouds: int = 20, seed: int = 5) -> str:
    rng = np.random.default_rng(seed)
    u0 = fibonacci_sphere(1500)
    ests = {k: SHFreeSpace(**v) for k, v in CONFIGS.items()}
    rows: dict[str, list[tuple[float, float, float]]] = {k: [] for k in CONFIGS}
    for _ in range(n_clouds):
        clutter = random_clutter(rng, n_spheres=10, n_boxes=6, extent=3.5, min_clearance=0.6)
        u = u0 @ np.linalg.qr(rng.normal(size=(3, 3)))[0]
        t = raycast(clutter, u, 8.0)
        dense = surface_samples(clutter, rng, spacing=0.03)
        for name, est in ests.items():
            reg = est.fit_directions(u, t)
            cert = certify(reg, dense, est.agent_radius)
            rows[name].append((cert.worst_violation, cert.violating_fraction, reg.volume()))
    base = np.mean([r[2] for r in rows["geometric, no margin"]])
    lines = [
        f"Margin study: {n_clouds} random clutter clouds, 1500 rays, r_agent 0.2 m, R 4.2 m, L 4",
        "",
        "| configuration | worst violation max (m) | median (m) | violating dirs | "
        "volume (m^3) | volume vs geometric |",
        "|---|---|---|---|---|---|",
    ]
    for name, vals in rows.items():
        a = np.array(vals)
        lines.append(
            f"| {name} | {a[:, 0].max():.3f} | {np.median(a[:, 0]):.3f} | "
            f"{100 * a[:, 1].mean():.2f}% | {a[:, 2].mean():.1f} | "
            f"{100 * (a[:, 2].mean() / base - 1):+.0f}% |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    print(main(int(sys.argv[1]) if len(sys.argv) > 1 else 20))
