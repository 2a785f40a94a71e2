"""The reference a scenario offers an agent of radius r: shortest path, narrowest passage, openness.

Computed on the exact scenario geometry (`sh_gym.scenarios.geometry`), from plain data:

1. A voxel grid over the flight bounds, edge `resolution_m` (default 0.15 m). A voxel
   is free when its centre lies inside the bounds and keeps at least r from every
   static obstacle and from the floor (exact signed distances).
2. `scipy.sparse.csgraph.dijkstra` from the goal over the free voxels, 26-connected
   (edge weight = centre distance). This gives the geodesic distance to the goal of
   every free voxel (`DistanceField`, used for mission progress).
3. The grid path from the start is shortened by string pulling: a vertex is skipped
   while the straight segment stays at least r from every obstacle and the floor
   (checked exactly at 2 cm spacing, so within 1 cm). The result is a collision-free
   polyline; its length is an upper bound of the true shortest length and, in our
   tests, within 1.5 % of it.
4. The narrowest passage: the largest clearance c* that some start-goal route keeps
   everywhere outside 1 m of start and goal (bisection on the clearance threshold,
   connectivity by `scipy.ndimage.label`). gap_m = 2 c*; relative_gap = gap_m / (2 r).
5. Traversability after AvoidBench: on a 1 m grid of checkpoints at the start's
   altitude, a checkpoint within 0.15 m of an obstacle scores 0, else the mean free
   length of 8 horizontal rays (45 deg apart) to the first obstacle or the bounds;
   averaged over checkpoints and divided by the agent diameter 2 r.

Moving obstacles are left out (the reference is for the static scene). Passages
narrower than about one voxel beyond the inflation may be missed (then the length is
inf). Units: metres; world frame, z up.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from sh_gym.scenarios.geometry import min_signed_distance

ENDPOINT_BALL_M = 1.0  # m around start and goal left out of the narrowest-passage search
TRAV_NEAR_M = 0.15  # AvoidBench: a checkpoint this close to an obstacle scores 0
TRAV_SPACING_M = 1.0  # AvoidBench: checkpoint grid spacing
SEGMENT_STEP_M = 0.02  # exact clearance checks along segments every 2 cm


@dataclass(frozen=True)
class GridConfig:
    """resolution_m: voxel edge (m). max_voxels: refuse grids larger than this."""

    resolution_m: float = 0.15
    max_voxels: int = 2_000_000

    def __post_init__(self) -> None:
        if not (self.resolution_m > 0 and math.isfinite(self.resolution_m)):
            raise ValueError(f"GridConfig.resolution_m must be > 0, got {self.resolution_m!r}")
        if self.max_voxels < 8:
            raise ValueError(f"GridConfig.max_voxels must be >= 8, got {self.max_voxels!r}")


@dataclass
class Reference:
    """A scenario's reference for agent radius r (see module docstring).

    length_m: shortest collision-free path length (inf if none); path: its vertices
    (k, 3); gap_m, relative_gap: narrowest passage; traversability (dimensionless).
    """

    length_m: float
    path: np.ndarray
    gap_m: float
    relative_gap: float
    traversability: float
    field: DistanceField | None = None


@dataclass
class VoxelScene:
    """The voxelised scene: grid origin (m), edge h (m), shape, clearance of every voxel
    centre (m, to static obstacles and floor), the free mask (clearance >= radius), and
    what exact segment checks need (static obstacles, radius, bounds)."""

    origin: np.ndarray
    h: float
    shape: tuple[int, int, int]
    clear: np.ndarray
    free: np.ndarray
    static: list
    radius: float
    bounds: tuple[np.ndarray, np.ndarray]

    def center(self, idx) -> np.ndarray:
        return self.origin + self.h * np.asarray(idx, dtype=float)

    def near_free(self, p) -> np.ndarray:
        """Free voxels within 2 voxels of p (index rows (k, 3)), nearest first."""
        p = np.asarray(p, dtype=float)
        base = np.round((p - self.origin) / self.h).astype(int)
        rng = np.arange(-2, 3)
        cand = base + np.stack(np.meshgrid(rng, rng, rng, indexing="ij"), -1).reshape(-1, 3)
        cand = cand[np.all((cand >= 0) & (cand < self.shape), axis=1)]
        cand = cand[self.free[tuple(cand.T)]]
        return cand[np.argsort(np.linalg.norm(self.center(cand) - p, axis=1))]

    def reachable(self, p, idx) -> bool:
        """Whether the segment from p to voxel idx keeps the radius (within one voxel)."""
        return segment_clear(self.static, p, self.center(idx), self.radius, self.bounds, self.h)


class DistanceField:
    """Geodesic distance (m) to the goal on the free voxels of `scene`; `at(p)` anywhere."""

    def __init__(self, scene: VoxelScene, dist: np.ndarray):
        self.scene, self.dist = scene, dist

    def at(self, p) -> float:
        """min over free voxels v within 2 voxels of p, reachable from p in a straight
        line, of |p - v| + dist(v); inf if there is none."""
        sc = self.scene
        cand = sc.near_free(p)
        if not len(cand):
            return math.inf
        total = self.dist[tuple(cand.T)] + np.linalg.norm(sc.center(cand) - p, axis=1)
        for i in np.argsort(total):
            if not math.isfinite(total[i]):
                break
            if sc.reachable(p, cand[i]):
                return float(total[i])
        return math.inf


def segment_clear(obstacles, a, b, radius: float, bounds, tol: float = 0.0) -> bool:
    """Whether segment a-b keeps `radius - tol` from obstacles and floor, inside bounds."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(2, int(math.ceil(np.linalg.norm(b - a) / SEGMENT_STEP_M)) + 1)
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    lo, hi = bounds
    if np.any(pts < lo - 1e-9) or np.any(pts > hi + 1e-9):
        return False
    clear = np.minimum(min_signed_distance(obstacles, pts), pts[:, 2])
    return bool(clear.min() >= radius - tol - 1e-12)


def _grid(bounds, h: float, max_voxels: int):
    lo, hi = (np.asarray(b, float) for b in bounds)
    shape = tuple(int(n) for n in np.floor((hi - lo) / h + 1e-9).astype(int) + 1)
    if int(np.prod(shape)) > max_voxels:
        raise ValueError(
            f"reference grid {shape} at {h} m has more than {max_voxels} voxels; use a "
            "coarser GridConfig.resolution_m"
        )
    axes = [lo[i] + h * np.arange(shape[i]) for i in range(3)]
    return lo, shape, axes


def _graph(free: np.ndarray, h: float):
    """Sparse symmetric 26-neighbour graph over free voxels; node = rank among free voxels."""
    node = np.full(free.shape, -1, dtype=np.int64)
    node[free] = np.arange(int(free.sum()))
    rows, cols, w = [], [], []
    for d in np.ndindex(3, 3, 3):
        off = np.array(d) - 1
        if tuple(off) <= (0, 0, 0):  # each undirected edge once (13 half-offsets)
            continue
        src = tuple(slice(max(0, -o), free.shape[i] - max(0, o)) for i, o in enumerate(off))
        dst = tuple(slice(max(0, o), free.shape[i] - max(0, -o)) for i, o in enumerate(off))
        a, b = node[src], node[dst]
        m = (a >= 0) & (b >= 0)
        rows.append(a[m])
        cols.append(b[m])
        w.append(np.full(int(m.sum()), h * float(np.linalg.norm(off))))
    n = int(free.sum())
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    return node, coo_matrix((ww, (r, c)), shape=(n, n)).tocsr()


def _string_pull(pts: np.ndarray, static, radius, bounds) -> np.ndarray:
    out = [pts[0]]
    anchor, j = 0, 2
    while j < len(pts):
        if not segment_clear(static, pts[anchor], pts[j], radius, bounds):
            anchor = j - 1
            out.append(pts[anchor])
        j += 1
    out.append(pts[-1])
    return np.asarray(out)


def _bottleneck(clear, start, goal, origin, h, radius) -> float:
    """Largest t such that start and goal connect through {clear >= t}, counting every
    voxel within ENDPOINT_BALL_M of start or goal with clearance >= radius as passable."""
    c = origin + h * np.stack(np.meshgrid(*[np.arange(n) for n in clear.shape], indexing="ij"), -1)
    near = (np.linalg.norm(c - start, axis=-1) <= ENDPOINT_BALL_M) | (
        np.linalg.norm(c - goal, axis=-1) <= ENDPOINT_BALL_M
    )
    si = tuple(np.round((start - origin) / h).astype(int))
    gi = tuple(np.round((goal - origin) / h).astype(int))
    structure = np.ones((3, 3, 3), dtype=bool)

    near &= clear >= radius

    def connected(t: float) -> bool:
        ok = (clear >= t) | near
        ok[si] = ok[gi] = True
        lab, _ = ndimage.label(ok, structure=structure)
        return lab[si] == lab[gi]

    lo, hi = radius, float(np.max(clear))
    if not connected(lo):
        return 0.0
    for _ in range(int(math.ceil(math.log2(max(hi, h) / (h / 8)))) + 1):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if connected(mid) else (lo, mid)
    return lo


def traversability(static, bounds, altitude: float, radius: float) -> float:
    """AvoidBench's traversability on our geometry (see module docstring)."""
    from sh_gym.scenarios.raycast import cast_rays

    lo, hi = (np.asarray(b, float) for b in bounds)
    xs = np.arange(lo[0] + TRAV_SPACING_M / 2, hi[0], TRAV_SPACING_M)
    ys = np.arange(lo[1] + TRAV_SPACING_M / 2, hi[1], TRAV_SPACING_M)
    ang = np.arange(8) * np.pi / 4
    dirs = np.stack([np.cos(ang), np.sin(ang), np.zeros(8)], -1)
    scores = []
    for x in xs:
        for y in ys:
            p = np.array([x, y, altitude])
            if static and min_signed_distance(static, p)[0] < TRAV_NEAR_M:
                scores.append(0.0)
                continue
            with np.errstate(divide="ignore"):
                to_wall = np.where(
                    dirs[:, :2] > 0, (hi[:2] - p[:2]) / dirs[:, :2], (lo[:2] - p[:2]) / dirs[:, :2]
                )
            wall = np.min(np.where(np.abs(dirs[:, :2]) > 1e-12, to_wall, np.inf), axis=1)
            hit = cast_rays(static, p, dirs, floor=False) if static else np.full(8, np.inf)
            scores.append(float(np.mean(np.minimum(hit, wall))))
    return float(np.mean(scores)) / (2.0 * radius) if scores else math.nan


def compute_reference(
    obstacles: Sequence,
    start,
    goal,
    bounds_min,
    bounds_max,
    agent_radius: float,
    config: GridConfig | None = None,
) -> Reference:
    """The reference of a scene (static `obstacles`) for an agent of radius `agent_radius` (m)."""
    cfg = config or GridConfig()
    h, r = cfg.resolution_m, float(agent_radius)
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    static = [o for o in obstacles if getattr(o, "motion", None) is None]
    bounds = (np.asarray(bounds_min, float), np.asarray(bounds_max, float))
    origin, shape, axes = _grid(bounds, h, cfg.max_voxels)
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    clear = np.minimum(min_signed_distance(static, centres), centres[:, 2]).reshape(shape)
    scene = VoxelScene(origin, h, shape, clear, clear >= r, static, r, bounds)
    free = scene.free
    node, graph = _graph(free, h)
    trav = traversability(static, bounds, float(start[2]), r)
    gap = 2.0 * _bottleneck(clear, start, goal, origin, h, r)
    none = Reference(math.inf, np.zeros((0, 3)), gap, gap / (2 * r), trav)
    g_snap = [c for c in scene.near_free(goal) if scene.reachable(goal, c)]
    s_snap = [c for c in scene.near_free(start) if scene.reachable(start, c)]
    if not g_snap or not s_snap:
        return none
    gnode = node[tuple(g_snap[0])]
    dist_nodes, pred = dijkstra(graph, directed=False, indices=gnode, return_predecessors=True)
    dist = np.full(shape, np.inf)
    dist[free] = dist_nodes + float(np.linalg.norm(origin + h * g_snap[0] - goal))
    fld = DistanceField(scene, dist)
    best = min(s_snap, key=lambda c: dist[tuple(c)] + float(np.linalg.norm(origin + h * c - start)))
    if not math.isfinite(dist[tuple(best)]):
        none.field = fld
        return none
    free_idx = np.argwhere(free)  # node k -> voxel free_idx[k] (row-major, as in _graph)
    chain, k = [], int(node[tuple(best)])
    while k >= 0:
        chain.append(free_idx[k])
        k = int(pred[k]) if k != gnode else -1
    pts = np.vstack([start, origin + h * np.asarray(chain, float), goal])
    path = _string_pull(pts, static, r, bounds)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return Reference(length, path, gap, gap / (2 * r), trav, fld)
