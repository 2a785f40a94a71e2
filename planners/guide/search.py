"""Shortest paths on a voxel grid inflated by the agent radius (`scipy.sparse.csgraph`).

The grid's cells are the nodes of a lattice (`connectivity` neighbours: 6 faces; 10 = the 8
horizontal neighbours plus up and down, the default; 18 adds the vertical diagonals; 26 the
corners) in which a step from cell a to its neighbour b costs `|a - b| * c_b` (in cells: the
length times the cost of the cell entered), with per-cell costs

    c = inf                                 occupied cell (never entered)
    c = inflated_cost                       free, but its centre within `inflation` m of an
                                            occupied centre (the agent would touch it)
    c = 1 + proximity_weight * max(0, 1 - d / clearance)   otherwise, d = distance (m)
                                            to the nearest occupied centre

Inflated cells are expensive rather than forbidden, so a drone that starts (or drifts) inside
the inflation still gets a way out, and a gap the grid's discretisation closes is still
preferred to a long detour only when nothing else exists. Unknown cells are free.

One Dijkstra from the goal (`scipy.sparse.csgraph.dijkstra`) over the reversed steps gives
every cell's cost-to-go and successor, so the path from wherever the drone is now is a walk
along successors, with no new search until the map blocks it. An occupied cell can be left
(its own cost is never paid: the drone may start in one after a close pass) but never
entered. The lattice's sparsity pattern depends only on the grid shape and is built once per
shape (`lattice`, cached); a search only writes its edge weights, row by row.

Cost on the development machine (2 cores, shared), 80 x 60 x 20 cells: Dijkstra about 3x
faster at 10 neighbours than at 26, which is why 10 is the default.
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


CONNECTIVITY = (6, 10, 18, 26)


def _offsets(connectivity: int) -> list[tuple[int, int, int]]:
    if connectivity not in CONNECTIVITY:
        raise ValueError(f"connectivity must be one of {CONNECTIVITY}, got {connectivity!r}")
    out = []
    for off in itertools.product((-1, 0, 1), repeat=3):
        k = sum(map(abs, off))
        if k == 0:
            continue
        if connectivity == 10 and k == 2 and off[2] != 0:
            continue
        if (connectivity in (6, 10) and k == 3) or (connectivity == 6 and k == 2):
            continue
        if connectivity == 18 and k == 3:
            continue
        out.append(off)
    return out


@functools.lru_cache(maxsize=4)
def lattice(shape: tuple[int, int, int], connectivity: int = 10) -> tuple[csr_matrix, np.ndarray]:
    """The lattice over `shape`: (csr matrix of step lengths in cells, each row's number of
    entries). Cached per shape; callers must copy before writing."""
    n = int(np.prod(shape))
    idx = np.arange(n, dtype=np.int64).reshape(shape)
    src, dst, length = [], [], []
    for off in _offsets(connectivity):
        a = tuple(slice(max(0, -d), s - max(0, d)) for d, s in zip(off, shape, strict=True))
        b = tuple(slice(max(0, d), s - max(0, -d)) for d, s in zip(off, shape, strict=True))
        src.append(idx[a].ravel())
        dst.append(idx[b].ravel())
        length.append(np.full(src[-1].size, float(np.linalg.norm(off))))
    g = csr_matrix(
        (np.concatenate(length), (np.concatenate(src), np.concatenate(dst))), shape=(n, n)
    )
    g.sort_indices()
    g.indices = g.indices.astype(np.int32)
    g.indptr = g.indptr.astype(np.int32)
    return g, np.diff(g.indptr)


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

    def __init__(self, shape: tuple[int, int, int], connectivity: int = 10) -> None:
        self.shape = tuple(int(s) for s in shape)
        self.connectivity = int(connectivity)
        base, self._degree = lattice(self.shape, self.connectivity)
        self._length = base.data.copy()
        self._graph = base.copy()

    def search(self, costs: np.ndarray, goal: int) -> CostField:
        """Cost-to-go to flat cell `goal` from every cell, on per-cell `costs` (>= 1 or inf).

        The search runs from the goal over reversed steps: the reversed step u -> w stands for
        the drone's step w -> u and costs |u - w| * c_u, a weight of row u.
        """
        c = np.asarray(costs, dtype=float).reshape(-1)
        g = self._graph
        g.data = self._length * np.repeat(c, self._degree)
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
