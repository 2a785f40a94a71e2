"""Top-down drawings of the guide: the map's occupied cells near one height, the guide path and
a horizontal slice of a free region. World frame, metres; matplotlib is imported by the caller
(these functions only call methods of the axes they are given)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from planners.guide.voxel_map import VoxelMap

__all__ = ["draw_map_slice", "draw_path", "draw_region_slice"]


def draw_map_slice(ax, vmap: VoxelMap, z: float, band: float = 0.3, **style) -> None:
    """Occupied cells whose centre lies within `band` (m) of height `z` (m), as squares."""
    k = (vmap.lo[2] + (np.arange(vmap.shape[2]) + 0.5) * vmap.resolution - z) ** 2 <= band**2
    occ = vmap.occupied[:, :, k].any(axis=2)
    extent = (vmap.lo[0], vmap.lo[0] + occ.shape[0] * vmap.resolution)
    extent += (vmap.lo[1], vmap.lo[1] + occ.shape[1] * vmap.resolution)
    style = {"cmap": "Greys", "vmin": 0, "vmax": 1.6, "alpha": 0.9} | style
    ax.imshow(np.where(occ, 1.0, np.nan).T, origin="lower", extent=extent, **style)


def draw_path(ax, path: np.ndarray, **style) -> None:
    """A guide path (m, 3) (world, m) as a line in x-y."""
    p = np.asarray(path, dtype=float).reshape(-1, 3)
    ax.plot(p[:, 0], p[:, 1], **({"color": "tab:green", "lw": 2.0} | style))


def draw_region_slice(
    ax, radius: Callable[[np.ndarray], np.ndarray], center: np.ndarray, n: int = 180, **style
) -> None:
    """The horizontal slice through `center` (3,) (world, m) of a star-shaped region with
    radius function `radius` (unit vectors (k, 3) -> m), as a closed outline."""
    a = np.linspace(0.0, 2 * np.pi, n)
    u = np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)
    r = np.maximum(np.asarray(radius(u), dtype=float).reshape(-1), 0.0)
    c = np.asarray(center, dtype=float).reshape(3)
    style = {"color": "tab:blue", "lw": 1.5} | style
    ax.fill(c[0] + r * u[:, 0], c[1] + r * u[:, 1], alpha=0.15, color=style["color"])
    ax.plot(c[0] + r * u[:, 0], c[1] + r * u[:, 1], **style)
