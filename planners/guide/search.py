"""Shortest paths on a voxel grid inflated by the agent radius (`scipy.sparse.csgraph`).

The grid's cells are the nodes of a 26-connected lattice whose edge (a, b) costs
`|a - b| * (c_a + c_b) / 2` (in cells), with per-cell costs

    c = inf                                 occupied cell (never entered)
    c = inflated_cost                       free, but its centre within `inflation` m of an
                                            occupied centre (the agent would touch it)
    c = 1 + proximity_weight * max(0, 1 - d / clearance)   otherwise, d = distance (m)
                                            to the nearest occupied centre

Inflated cells are expensive rather than forbidden, so a drone that starts (or drifts) inside
the inflation still gets a way out, and a gap the grid's discretisation closes is still
preferred to a long detour only when nothing else exists. Unknown cells are free.

One Dijkstra from the goal (`scipy.sparse.csgraph.dijkstra`) gives every cell's cost-to-go
and successor, so the path from wherever the drone is now is a walk along successors, with
no new search until the map blocks it. The lattice's sparsity pattern depends only on the
grid shape and is built once per shape (`lattice`, cached).
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

__all__ = ["CostField", "GridSearch", "cell_costs", "lattice"]


@functools.lru_cache(maxsize=4)
def lattice(shape: tuple[int, int, int]) -> tuple[csr_matrix, np.ndarray]:
    """The 26-connected lattice over `shape`: (csr matrix of edge lengths in cells, the
    row index of every stored entry). Cached per shape; callers must copy before writing."""
    n = int(np.prod(shape))
    idx = np.arange(n, dtype=np.int64).reshape(shape)
    src, dst, length = [], [], []
    for off in itertools.product((-1, 0, 1), repeat=3):
        if off == (0, 0, 0):
            continue
        a = tuple(slice(max(0, -d), s - max(0, d)) for d, s in zip(off, shape, strict=True))
        b = tuple(slice(max(0, d), s - max(0, -d)) for d, s in zip(off, shape, strict=True))
        src.append(idx[a].ravel())
        dst.append(idx[b].ravel())
        length.append(np.full(src[-1].size, float(np.linalg.norm(off))))
    g = csr_matrix(
        (np.concatenate(length), (np.concatenate(src), np.concatenate(dst))), shape=(n, n)
    )
    g.sort_indices()
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(g.indptr))
    return g, rows


def cell_costs(
    occupied: np.ndarray,
    resolution: float,
    inflation: float,
    inflated_cost: float = 25.0,
    clearance: float = 0.8,
    proximity_weight: float = 1.0,
    blocked_margin: np.ndarray | None = None,
) -> np.ndarray:
    """Per-cell traversal cost (see the module docstring); same shape as `occupied`.

    resolution (m), inflation (m), clearance (m). blocked_margin: optional bool grid of
    extra inflated cells (the strip along the flight bounds the drone must keep out of).
    """
    occ = np.asarray(occupied, dtype=bool)
    if occ.any():
        d = ndimage.distance_transform_edt(~occ, sampling=resolution)
    else:
        d = np.full(occ.shape, np.inf)
    cost = 1.0 + proximity_weight * np.clip(1.0 - d / clearance, 0.0, None)
    inflated = d <= inflation
    if blocked_margin is not None:
        inflated |= blocked_margin
    cost[inflated] = inflated_cost
    cost[occ] = np.inf
    return cost


@dataclass
class CostField:
    """The result of one search: cost-to-go (in cells x cost) and successor of every cell
    (flat indices into the grid; -9999 where none), for the costs it was computed on."""

    goal: int
    cost_to_go: np.ndarray
    successor: np.ndarray
    costs: np.ndarray

    def reachable(self, cell: int) -> bool:
        return bool(np.isfinite(self.cost_to_go[cell]))


class GridSearch:
    """Dijkstra from the goal cell over the lattice of a fixed grid shape."""

    def __init__(self, shape: tuple[int, int, int]) -> None:
        self.shape = tuple(int(s) for s in shape)
        base, self._rows = lattice(self.shape)
        self._length = base.data.copy()
        self._graph = base.copy()

    def search(self, costs: np.ndarray, goal: int) -> CostField:
        """Cost-to-go to flat cell `goal` from every cell, on per-cell `costs` (>= 1 or inf).

        Edges are symmetric, so one search from the goal serves every start.
        """
        c = np.asarray(costs, dtype=float).reshape(-1)
        g = self._graph
        g.data = self._length * 0.5 * (c[self._rows] + c[g.indices])
        dist, pred = dijkstra(g, directed=True, indices=int(goal), return_predecessors=True)
        return CostField(int(goal), dist, pred, c.copy())

    def path(self, field: CostField, start: int, max_cells: int | None = None) -> np.ndarray:
        """Flat cells from `start` to the goal along successors ((0,) if unreachable);
        at most `max_cells` of them (None: all)."""
        if not field.reachable(start):
            return np.zeros(0, dtype=np.int64)
        limit = field.cost_to_go.size if max_cells is None else int(max_cells)
        out = [int(start)]
        succ = field.successor
        while out[-1] != field.goal and len(out) < limit:
            nxt = int(succ[out[-1]])
            if nxt < 0:
                break
            out.append(nxt)
        return np.asarray(out, dtype=np.int64)

    def entry_cell(self, field: CostField, cell_ijk: np.ndarray, reach: int = 2) -> int | None:
        """The drone's own cell if it has a way to the goal, else the nearest such cell within
        `reach` cells (ties: lowest cost-to-go; the drone's cell can be occupied after a close
        pass). Nearest, not cheapest, so that a thin wall is never jumped. None if none."""
        ijk = np.asarray(cell_ijk, dtype=np.int64).reshape(3)
        own = int(np.ravel_multi_index(ijk, self.shape))
        if field.reachable(own):
            return own
        lo = np.maximum(ijk - reach, 0)
        hi = np.minimum(ijk + reach + 1, self.shape)
        grids = np.meshgrid(*[np.arange(a, b) for a, b in zip(lo, hi, strict=True)], indexing="ij")
        cand = np.stack([g.ravel() for g in grids], axis=1)
        flat = np.ravel_multi_index(cand.T, self.shape)
        ok = np.isfinite(field.cost_to_go[flat])
        if not ok.any():
            return None
        d = np.linalg.norm(cand - ijk, axis=1)
        order = np.lexsort((field.cost_to_go[flat][ok], d[ok]))
        return int(flat[ok][order[0]])
