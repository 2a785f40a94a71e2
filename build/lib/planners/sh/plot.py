"""Matplotlib views of a fit: 3D (measured points, sphere points, surface) and a top-down slice.

Body-centred, world-aligned axes, metres. matplotlib is imported lazily (only here).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planners.sh.region import SHRegion

__all__ = ["plot_fit"]


def plot_fit(
    region: SHRegion,
    points: np.ndarray,
    sphere_points: np.ndarray | None = None,
    no_hit_points: np.ndarray | None = None,
    obstacle_points: np.ndarray | None = None,
    agent_radius: float | None = None,
    title: str = "",
    path: str | None = None,
) -> Any:
    """Two panels: 3D surface with measured hits and sphere points; the ``z = 0`` slice.

    Args:
        region: the fitted region.
        points: measured cloud ``(n, 3)`` (hits and no-hit points, already in metres).
        sphere_points: optional ``(N, 3)`` points on the sphere bound (e.g. ``b * u_k``).
        no_hit_points: optional no-hit rays pulled in to ``R`` (drawn faintly).
        obstacle_points: optional dense obstacle cloud, drawn in the slice as ground truth.
        agent_radius: if given, the slice also shows the region dilated by the agent radius
            (what the agent's hull may sweep).
        path: if given, the figure is saved there (PNG) and closed.

    Returns:
        The matplotlib figure (``None`` if it was saved and closed).
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 5.6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    x, y, z = region.mesh(60, 120)
    ax.plot_surface(x, y, z, color="tab:green", alpha=0.35, linewidth=0, shade=True)
    p = np.asarray(points, dtype=np.float64)
    ax.scatter(*p.T, s=3, c="tab:red", label="measured hits", depthshade=False)
    if no_hit_points is not None:
        ax.scatter(*np.asarray(no_hit_points).T, s=1, c="0.6", alpha=0.4, label="no-hit rays at R")
    if sphere_points is not None:
        sp = np.asarray(sphere_points)
        ax.scatter(*sp.T, s=2, c="tab:blue", alpha=0.5, label="sphere points (bound b)")
    lim = float(np.max(np.abs(p))) if p.size else 1.0
    if no_hit_points is not None and len(no_hit_points):
        lim = max(lim, float(np.max(np.abs(no_hit_points))))
    for setlim in (ax.set_xlim, ax.set_ylim, ax.set_zlim):
        setlim(-lim, lim)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or f"SH region, L = {region.order}, status {region.status.value}")

    ax2 = fig.add_subplot(1, 2, 2)
    phi = np.linspace(0.0, 2.0 * math.pi, 721)
    u = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    r = np.maximum(region.radius(u), 0.0)
    if obstacle_points is not None:
        o = np.asarray(obstacle_points)
        sl = np.abs(o[:, 2]) < 0.03
        ax2.scatter(o[sl, 0], o[sl, 1], s=1, c="0.4", label="obstacles (z = 0 slice)")
    near = np.abs(p[:, 2]) < 0.15 * np.linalg.norm(p, axis=1) if p.size else []
    ax2.scatter(p[near, 0], p[near, 1], s=4, c="tab:red", label="measured hits near z = 0")
    ax2.plot(r * u[:, 0], r * u[:, 1], c="tab:green", lw=2, label="r_SH (centre region)")
    if agent_radius:
        # Outer boundary of the region dilated by the agent radius, approximated radially.
        ax2.plot(
            (r + agent_radius) * u[:, 0],
            (r + agent_radius) * u[:, 1],
            c="tab:green",
            lw=1,
            ls="--",
            label="+ agent radius",
        )
    ax2.plot(0, 0, "k+", ms=10)
    ax2.set_aspect("equal")
    ax2.set_xlim(-lim, lim)
    ax2.set_ylim(-lim, lim)
    ax2.set_xlabel("x (m)")
    ax2.set_ylabel("y (m)")
    ax2.set_title("top-down slice z = 0")
    ax2.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return None
    return fig


def demo_figure(path: str = "docs/img/sh_fit.png", seed: int = 3) -> None:
    """The README figure: a random clutter cloud, its fit, and the z = 0 slice."""
    from planners.sh.estimator import SHFreeSpace
    from planners.sh.synthetic import random_clutter, raycast, surface_samples

    rng = np.random.default_rng(seed)
    est = SHFreeSpace()
    clutter = random_clutter(rng, n_spheres=8, n_boxes=5, extent=3.5, min_clearance=0.7)
    from planners.sh.sampling import fibonacci_sphere

    u = fibonacci_sphere(1500)
    t = raycast(clutter, u, est.radius)
    region = est.fit_directions(u, t)
    hits = u[t < est.radius] * t[t < est.radius, None]
    misses = u[t >= est.radius] * est.radius
    sphere = est.lsq.sphere_dirs * est.bound
    dense = surface_samples(clutter, rng, spacing=0.03)
    dense = dense[np.linalg.norm(dense, axis=1) < est.radius]
    plot_fit(
        region,
        hits,
        sphere_points=sphere,
        no_hit_points=misses,
        obstacle_points=dense,
        agent_radius=est.agent_radius,
        title=f"SH fit, L = 4: {len(hits)} hits, R = {est.radius:.1f} m, r = {est.agent_radius} m",
        path=path,
    )


if __name__ == "__main__":
    import sys

    demo_figure(*sys.argv[1:2])
