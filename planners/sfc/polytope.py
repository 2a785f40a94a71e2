"""The safe-flight-corridor polytope for one scan: pydecomp (DecompUtil) plus the agent's size.

Frame: world frame, metres. Inside is ``A p <= b`` with unit-length rows of ``A``.

Liu et al. (RA-L 2017) grow, around a seed segment of the path, an ellipsoid that holds no
obstacle point, then cut space by the tangent plane at the nearest remaining point until every
point is outside; DecompUtil implements it and PyPI's ``pydecomp`` 2.0.0 wraps it. DecompUtil
knows nothing of the robot's size: its planes pass through obstacle points. Here each face is
moved in by the inflation radius ``R`` (agent radius + safety margin), which keeps the ball of
radius ``R`` around every point the plane excluded outside (the rows are unit vectors), and:

1. **clip**: 14 planes (the 6 axis and 8 diagonal directions) at ``radius - R`` from the drone
   bound the polytope to the radius of concern. No-hit rays add no points (pulled in to the
   radius of concern as SH-MPC does, they made DecompUtil return 67-325 faces on the built-in
   scenarios' first scans, against 10-19 without them).
2. **repair**: a shrunk face can pass closer to the drone than its *room* (the plane is
   tangent to DecompUtil's ellipsoid, not to the drone). The room of a face with normal
   ``n`` is ``keep_inside + braking_time * max(0, n . v)`` (``v`` the drone's velocity):
   the plan margin plus the distance a first-order velocity loop with time constant
   ``braking_time`` covers while the velocity component into the face decays to zero, so the
   MPC can stop inside every face the repair touches (without it, a face at ``keep_inside``
   with the drone flying into it left the MPC infeasible by construction: Forest seed 31,
   docs/bench/sfc_sweep/forest31.md). Such faces move out until the drone has that room,
   and every point ``q`` that then touches the polytope gets, nearest first, a plane tangent
   to its inflated ball whose normal is the moved face's, tilted towards ``q - p0`` just
   enough to leave the drone the room of the tilted normal (`tilted_normal`, iterated
   because the room depends on the normal; radial where that is impossible). The result
   contains the drone whenever no point is within ``R`` of it. Tilted planes each exclude
   few points; if they come to more than ``max_faces``, the repair is redone with radial
   planes (normal ``q - p0``, the farthest from the drone; fewer, blunter faces).
3. **check**: the same loop runs on every point at the end, so the exclusion holds by
   construction, whatever the decomposition returned.
4. **prune**: faces that do not touch the polytope (qhull's half-space intersection) are
   dropped, so the MPC gets the few faces that matter; if more than ``max_faces`` remain the
   nearest are kept and the polytope is marked ``TRUNCATED`` (it may then miss a point).

5. **sampling margin**: an obstacle can hide between neighbouring rays. SH-MPC shortens each
   ray's free distance ``f`` to ``f - scale * f * delta`` (`planners.sh.preprocess.
   angular_margin`, ``delta`` the ray spacing); the polytope gets the same formula: its
   free distance along every direction from the drone (each face's slack ``b - A p0``)
   is shortened by ``scale * slack * delta``, a homothety about the drone by
   ``1 - scale * delta`` that keeps its angular openings (a gap stays a gap) and pulls its
   reach in, as SH-MPC's margin does to the star-shaped region. The repair asks for its
   room divided by that factor, so the room holds after it; exclusion only improves. A face
   the room could not be had for (a radial plane at a hit nearer than ``R`` plus the room)
   keeps at least ``min(slack, keep_inside)``, so the drone can stay where it is.

If some point is within ``R`` of the drone there is no such polytope: status ``INFEASIBLE``.
"""

from __future__ import annotations

import enum
import itertools
from dataclasses import dataclass, field

import numpy as np

from planners.sh.preprocess import angular_margin

__all__ = [
    "DecompStatus",
    "SafePolytope",
    "clip_normals",
    "excluded_distance",
    "safe_polytope",
    "decompose",
    "tilted_normal",
    "require_pydecomp",
]

EXTRA_HINT = "pip install 'sh-gym[sfc]' (pins pydecomp==2.0.0)"


class DecompStatus(str, enum.Enum):
    """``OK``; ``INFEASIBLE``: a point is within the inflation radius of the drone (no
    polytope); ``TRUNCATED``: more than ``max_faces`` faces were needed and only the nearest
    were kept (the exclusion may fail); ``EMPTY``: no point to avoid (the clip only)."""

    OK = "ok"
    INFEASIBLE = "infeasible"
    TRUNCATED = "truncated"
    EMPTY = "empty"


@dataclass(frozen=True)
class SafePolytope:
    """A convex free region for the drone's centre: ``{p : A p <= b}`` (world frame, m).

    A: (k, 3) unit outward normals. b: (k,) offsets (m), already shrunk by the inflation
    radius. position: (3,) the drone when it was built. status: `DecompStatus`.
    n_decomp: faces DecompUtil returned; n_repaired: faces added by the repair and check
    loop (see the module docstring); n_pruned: redundant faces dropped.
    vertices: (v, 3) the polytope's vertices, or None when qhull was not run.
    """

    A: np.ndarray
    b: np.ndarray
    position: np.ndarray
    status: DecompStatus
    n_decomp: int = 0
    n_repaired: int = 0
    n_pruned: int = 0
    vertices: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    @property
    def n_faces(self) -> int:
        return int(self.A.shape[0])

    def slack(self, p: np.ndarray) -> np.ndarray:
        """(m,) min over faces of b - A p (m) for points (m, 3): >= 0 inside."""
        p = np.atleast_2d(np.asarray(p, dtype=float))
        if self.A.shape[0] == 0:
            return np.full(p.shape[0], np.inf)
        return np.min(self.b[None, :] - p @ self.A.T, axis=1)

    def contains(self, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(m,) bool: points (m, 3) at least ``margin`` (m) inside every face."""
        return self.slack(p) >= margin

    def padded(self, max_faces: int, pad_offset: float = 1e3) -> tuple[np.ndarray, np.ndarray]:
        """(A (max_faces, 3), b (max_faces,)) with inactive rows (0 . p <= pad_offset)."""
        k = self.n_faces
        if k > max_faces:
            raise ValueError(f"polytope has {k} faces, more than max_faces={max_faces}")
        A = np.zeros((max_faces, 3))
        b = np.full(max_faces, float(pad_offset))
        A[:k], b[:k] = self.A, self.b
        return A, b


def clip_normals() -> np.ndarray:
    """(14, 3) unit normals: the 6 axis and 8 diagonal directions."""
    axes = np.vstack([np.eye(3), -np.eye(3)])
    diag = np.array(list(itertools.product((-1.0, 1.0), repeat=3))) / np.sqrt(3.0)
    return np.vstack([axes, diag])


def excluded_distance(A: np.ndarray, b: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(n,) max over faces of A_i q - b_i (m) for points q (n, 3): a point's ball of radius
    R misses the polytope if this is >= R (a sufficient test with unit rows)."""
    if A.shape[0] == 0:
        return np.full(points.shape[0], -np.inf)
    return np.max(points @ A.T - b[None, :], axis=1)


def require_pydecomp():
    """The `pydecomp` module, or ImportError naming the extra that installs it."""
    try:
        import pydecomp
    except ImportError as exc:
        raise ImportError(f"the sfc-mpc planner needs pydecomp: {EXTRA_HINT} ({exc})") from None
    return pydecomp


def decompose(points: np.ndarray, seed: np.ndarray, box: float) -> tuple[np.ndarray, np.ndarray]:
    """DecompUtil's polytope around the segment ``seed`` (2, 3) among ``points`` (n, 3).

    box (m): half-size of the local box around the segment (DecompUtil ignores points
    outside it, and its 6 faces bound the result). Returns (A (k, 3), b (k,)) with unit rows,
    planes through obstacle points (no robot radius). Raises ImportError naming the extra if
    pydecomp is not installed.
    """
    pydecomp = require_pydecomp()
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    path = np.ascontiguousarray(seed, dtype=np.float64).reshape(2, 3)
    A_list, b_list = pydecomp.convex_decomposition_3D(pts, path, np.array([[box, box, box]]))
    A = np.asarray(A_list[0], dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b_list[0], dtype=np.float64).reshape(-1)
    norm = np.linalg.norm(A, axis=1)
    keep = norm > 1e-12
    return A[keep] / norm[keep, None], b[keep] / norm[keep]


def tilted_normal(w: np.ndarray, preferred: np.ndarray, clearance: float) -> np.ndarray:
    """The unit normal n nearest ``preferred`` with n . w >= clearance (w = q - p0, m).

    The plane n . x = n . q - R then excludes the ball of radius R around q and keeps the
    drone ``clearance - R`` inside. Radial (w / |w|) when |w| <= clearance (the best there
    is) or when ``preferred`` is parallel to w.
    """
    dist = float(np.linalg.norm(w))
    w_hat = w / dist
    n0 = np.asarray(preferred, dtype=float)
    if dist <= clearance:
        return w_hat
    if n0 @ w >= clearance:
        return n0 / np.linalg.norm(n0)
    t = n0 - (n0 @ w_hat) * w_hat
    t_norm = float(np.linalg.norm(t))
    if t_norm < 1e-9:
        return w_hat
    c = clearance / dist
    return c * w_hat + np.sqrt(1.0 - c * c) * (t / t_norm)


def _room(n: np.ndarray, keep_inside: float, velocity: np.ndarray, braking_time: float):
    """The room (m) a face with unit normal(s) ``n`` (..., 3) must leave the drone:
    ``keep_inside + braking_time * max(0, n . v)`` (v world m/s, braking_time s)."""
    return keep_inside + braking_time * np.maximum(0.0, n @ velocity)


def _exclude_all(
    A: np.ndarray,
    b: np.ndarray,
    points: np.ndarray,
    p0: np.ndarray,
    inflation: float,
    keep_inside: float = 0.0,
    dropped: tuple[np.ndarray, np.ndarray] | None = None,
    velocity: np.ndarray | None = None,
    braking_time: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Add, nearest first, a plane tangent to the inflated ball of every point q that the
    polytope (A, b) still touches; returns (A, b, planes added).

    Its normal is the one nearest the moved DecompUtil face that excluded q (``dropped``:
    (normals, offsets) before the shrink and the move), tilted just enough to keep the drone
    the face's room inside (`_room`: ``keep_inside`` plus the braking room of ``velocity``
    (3,) m/s over ``braking_time`` s into the face; `tilted_normal`); radial (q - p0) for a
    point no dropped face excluded. So a repaired face keeps DecompUtil's orientation as far
    as it can, rather than turning across the direction of travel.
    """
    added = 0
    if points.shape[0] == 0:
        return A, b, added
    v = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=float).reshape(3)
    rel = points - p0
    dist = np.linalg.norm(rel, axis=1)
    order = np.argsort(dist)
    rel, dist, pts = rel[order], dist[order], points[order]
    tol = 1e-9
    todo = excluded_distance(A, b, pts) < inflation - tol
    has_dropped = dropped is not None and dropped[0].shape[0] > 0
    while todo.any():
        i = int(np.argmax(todo))  # the nearest point still touching the polytope
        preferred = rel[i] / dist[i]
        if has_dropped:
            gap = dropped[0] @ pts[i] - dropped[1]
            j = int(np.argmax(gap))
            if gap[j] >= -tol:
                preferred = dropped[0][j]
        # The room depends on the normal and the normal on the room: a few fixed-point
        # steps, the clearance only growing (radial once it reaches the point's distance).
        c = inflation + keep_inside
        for _ in range(_ROOM_ITERATIONS):
            n = tilted_normal(rel[i], preferred, c)
            need = inflation + float(_room(n, keep_inside, v, braking_time))
            if n @ rel[i] >= need - tol or c >= dist[i]:
                break
            c = min(max(c, need), float(dist[i]))
        off = float(n @ pts[i]) - inflation
        A = np.vstack([A, n[None]])
        b = np.append(b, off)
        added += 1
        todo &= (pts @ n - off) < inflation - tol
    return A, b, added


# Most fixed-point steps of the repair's room (cf_perface.py had 5, which left one face in 40
# random clouds 0.4 mm short; the steps stop once the room is met).
_ROOM_ITERATIONS = 50


def _prune(A: np.ndarray, b: np.ndarray, p0: np.ndarray):
    """Drop faces that do not touch the polytope; (A, b, vertices) or the input and None when
    qhull fails (e.g. the drone is too near a face for an interior point)."""
    from scipy.spatial import HalfspaceIntersection, QhullError

    try:
        hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), p0)
    except (QhullError, ValueError):
        return A, b, None
    verts = hs.intersections
    if not np.all(np.isfinite(verts)):
        return A, b, None
    touching = np.zeros(A.shape[0], dtype=bool)
    for facet in hs.dual_facets:
        touching[facet] = True
    return A[touching], b[touching], verts


def safe_polytope(
    points: np.ndarray,
    position: np.ndarray,
    seed_end: np.ndarray,
    inflation: float,
    radius: float,
    keep_inside: float = 0.0,
    max_faces: int = 32,
    consider_radius: float | None = None,
    velocity: np.ndarray | None = None,
    braking_time: float = 0.0,
    spacing: float = 0.0,
    margin_scale: float = 0.0,
) -> SafePolytope:
    """The drone's free polytope among lidar hits (see the module docstring).

    Args:
        points: (n, 3) lidar hits, world frame (m); non-finite rows are ignored.
        position: (3,) the drone, world frame (m). seed_end: (3,) the far end of the seed
            segment (from the drone, towards the local goal; kept in free space by the caller).
        inflation: R = agent radius + safety margin (m): faces move in by R.
        radius: radius of concern (m): the 14 clip planes sit at radius - R.
        keep_inside: faces closer than this to the drone (m) are repaired (the MPC keeps
            its constraint margin inside each face, so pass that).
        max_faces: most faces returned. consider_radius (m): points beyond it are ignored
            (default 1.5 x radius: beyond every clip vertex, at 1.24 x (radius - R), plus R).
        velocity: (3,) the drone's velocity, world frame (m/s); None: at rest.
        braking_time: s; every face the repair moves or adds leaves the drone
            ``keep_inside + braking_time * max(0, n . velocity)`` inside (0: ``keep_inside``).
        spacing: the lidar's angular ray spacing delta (rad); margin_scale: the sampling
            margin's scale (step 5; 0: off). ``margin_scale * spacing`` must be < 1.
    """
    p0 = np.asarray(position, dtype=np.float64).reshape(3)
    q = np.asarray(seed_end, dtype=np.float64).reshape(3)
    if not (np.isfinite(inflation) and inflation >= 0):
        raise ValueError(f"inflation must be >= 0 m, got {inflation!r}")
    if not (np.isfinite(radius) and radius > inflation):
        raise ValueError(f"radius must exceed inflation ({inflation} m), got {radius!r}")
    if int(max_faces) != max_faces or max_faces < 14:
        raise ValueError(f"max_faces must be an integer >= 14, got {max_faces!r}")
    if not (np.isfinite(braking_time) and braking_time >= 0):
        raise ValueError(f"braking_time must be >= 0 s, got {braking_time!r}")
    if not (np.isfinite(spacing) and spacing >= 0 and np.isfinite(margin_scale)):
        raise ValueError(f"spacing must be >= 0 rad, got {spacing!r}")
    if not (margin_scale >= 0 and margin_scale * spacing < 1):
        raise ValueError(
            f"margin_scale must be >= 0 with margin_scale * spacing < 1, got {margin_scale!r}"
        )
    # The sampling margin scales every slack by `shrink` at the end: ask the repair for more.
    shrink = 1.0 - float(margin_scale) * float(spacing)
    keep_plan = float(keep_inside)
    keep_inside, braking_time = keep_inside / shrink, braking_time / shrink
    v = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"velocity must be finite (m/s), got {v!r}")
    consider = 1.5 * radius if consider_radius is None else float(consider_radius)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    dist = np.linalg.norm(pts - p0, axis=1)
    pts, dist = pts[dist <= consider], dist[dist <= consider]
    Ac = clip_normals()
    bc = Ac @ p0 + (radius - inflation)
    if pts.shape[0] and dist.min() <= inflation:
        return SafePolytope(
            np.zeros((0, 3)), np.zeros(0), p0, DecompStatus.INFEASIBLE, info={"d_min": dist.min()}
        )
    n_decomp = 0
    if pts.shape[0]:
        if np.linalg.norm(q - p0) < 1e-3:
            raise ValueError("seed segment shorter than 1 mm")
        Ad, bd = decompose(pts, np.stack([p0, q]), consider)
        n_decomp = Ad.shape[0]
        bd = bd - inflation
        # Faces that leave the drone too little room (`_room`) move out until they leave
        # it that; the points that then touch them get tilted planes below.
        bd_kept = np.maximum(bd, Ad @ p0 + _room(Ad, keep_inside, v, braking_time))
        moved = bd_kept > bd
        A, b = np.vstack([Ad, Ac]), np.concatenate([bd_kept, bc])
        dropped = (Ad[moved], bd[moved] + inflation)
    else:
        A, b, dropped = Ac, bc, None
    A0, b0 = A, b
    A, b, n_rep = _exclude_all(A0, b0, pts, p0, inflation, keep_inside, dropped, v, braking_time)
    k0 = A.shape[0]
    A, b, verts = _prune(A, b, p0)
    repair = "tilted"
    if A.shape[0] > max_faces and dropped is not None:
        # Tilted planes each exclude few points; radial ones (fewer, blunter) instead.
        A, b, n_rep = _exclude_all(A0, b0, pts, p0, inflation, keep_inside, None, v, braking_time)
        k0 = A.shape[0]
        A, b, verts = _prune(A, b, p0)
        repair = "radial"
    status = DecompStatus.OK if pts.shape[0] else DecompStatus.EMPTY
    if A.shape[0] > max_faces:
        near = np.argsort(b - A @ p0)[:max_faces]
        A, b, status = A[near], b[near], DecompStatus.TRUNCATED
    if shrink < 1.0:  # the sampling margin: SH-MPC's formula on every slack
        slack = b - A @ p0
        # ...but never below keep_inside where the face had it: a radial plane at a hit too
        # near for the room (slack < keep_inside / shrink) would otherwise leave the drone
        # outside the plan margin where it stands, and every solve infeasible.
        floor = np.minimum(slack, keep_plan)
        margined = angular_margin(slack, spacing, margin_scale)
        b = A @ p0 + np.maximum(margined, floor)
        if np.any(floor > margined):
            A, b, verts = _prune(A, b, p0)
        elif verts is not None:
            verts = p0 + shrink * (verts - p0)
    info = {
        "d_min": float(dist.min()) if dist.size else np.inf,
        "n_points": int(pts.shape[0]),
        "repair": repair,
        "shrink": shrink,
    }
    return SafePolytope(A, b, p0, status, n_decomp, n_rep, k0 - A.shape[0], verts, info)
