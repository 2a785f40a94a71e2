"""``SHFreeSpace``: configuration plus a reusable fitter, cloud in, :class:`SHRegion` out.

Frame: body-centred (agent centre at the origin), world-aligned axes (rotate the lidar cloud
into world-aligned axes before fitting); metres. Never raises on bad *data* (NaN, empty,
intrusion): the result's :class:`FitStatus` says what happened and the region is the
documented fallback. Wrong array *shapes* are programming errors and raise ``ValueError``.
"""

from __future__ import annotations

import enum
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planners.sh.basis import n_coefficients, real_sh, sh_rotation
from planners.sh.fit import (
    FitMethod,
    QPSolver,
    SphereLSQ,
    direction_buckets,
    largest_sphere_radius,
)
from planners.sh.preprocess import (
    DirectionIndex,
    NeighbourTable,
    angular_margin,
    erode_geometric,
    erode_radial,
    radius_of_concern,
    split_cloud,
)
from planners.sh.region import FitStatus, SHRegion
from planners.sh.sampling import angular_spacing
from sh_gym.contract import ray_known

__all__ = ["Backend", "Erosion", "FitTables", "FreeDistances", "SHFreeSpace"]


class Backend(enum.Enum):
    """How the tabled geometric erosion runs: ``NUMBA`` (one compiled pass,
    `planners.sh.erosion_kernels`; the default, numpy where numba is missing) or ``NUMPY``
    (vectorised numpy: prefix search, repeat, ``minimum.at``)."""

    NUMBA = "numba"
    NUMPY = "numpy"


class Erosion(enum.Enum):
    """``GEOMETRIC``: first entry into an inflated point. ``RADIAL``: ``range - r``."""

    GEOMETRIC = "geometric"
    RADIAL = "radial"


@dataclass(frozen=True)
class FreeDistances:
    """Preprocessing output: measured directions ``(m, 3)`` and eroded free distances ``(m,)``.

    ``blocked`` marks true intrusions (eroded distance ``<= 0`` *before* the angular margin);
    ``free`` is after the margin and clipped at 0 (a coarse pattern must not fake an intrusion).
    ``directions`` are in the fit frame (rotated by ``rotation`` when one was given).
    ``buckets``: each direction's coarse direction bucket (fit speed-up), or None.
    ``ranges``: the ranges used (pulled in to ``R``), aligned with ``directions``.
    """

    directions: np.ndarray
    free: np.ndarray
    blocked: np.ndarray
    sphere_upper: np.ndarray | None
    n_invalid: int
    buckets: np.ndarray | None = None
    ranges: np.ndarray | None = None


TABLE_ALPHA_MAX = math.radians(45.0)
_WARNED: set[str] = set()


def _warn_once(message: str) -> None:
    if message not in _WARNED:
        _WARNED.add(message)
        warnings.warn(message, RuntimeWarning, stacklevel=3)


def _table_erode(table: NeighbourTable, rg: np.ndarray, r: float, cap: float) -> np.ndarray:
    from planners.sh.erosion_kernels import table_erode

    return table_erode(table, rg, r, cap)


# pair tables cover hits beyond r / sin(45 deg)


@dataclass
class _Pattern:
    """Per-pattern cache: KD-tree, spacing, buckets; pair tables and basis once it repeats."""

    index: DirectionIndex
    spacing: np.ndarray
    buckets: np.ndarray
    uses: int = 0
    ray_table: NeighbourTable | None = None
    sphere_table: NeighbourTable | None = None
    basis: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.median_spacing = float(np.median(self.spacing)) if self.spacing.size else 0.0


class FitTables:
    """The prepared, scan-independent tables of one `SHFreeSpace` (explicit, typed).

    lsq: the fixed QP part (`SphereLSQ`); sphere_index: KD-tree of its sphere points;
    main / other: the prepared ray pattern and a second slot for an odd one (e.g. a scan
    with unknown rays dropped), each a `_Pattern` (KD-tree, spacing, buckets, pair tables,
    basis). They depend only on the configuration and the ray pattern, never on a scan's
    ranges, so a fit's result never depends on which scan came before.
    """

    __slots__ = ("lsq", "sphere_index", "main", "other", "raw", "raw_pattern")

    def __init__(self) -> None:
        self.lsq: SphereLSQ | None = None
        self.sphere_index: DirectionIndex | None = None
        self.main: _Pattern | None = None
        self.other: _Pattern | None = None
        # `prepare`'s read-only copy of the pattern as given, and its `_Pattern`: a scan on
        # that very array with every range known skips validation and the pattern look-up.
        self.raw: np.ndarray | None = None
        self.raw_pattern: _Pattern | None = None


@dataclass(frozen=True)
class SHFreeSpace:
    """Spherical-harmonic free-space estimator (configuration + cached fitter).

    Attributes:
        order: SH degree ``L`` (``(L+1)**2`` coefficients).
        radius: radius of concern ``R`` (m); points beyond are pulled in to ``R``; default
            ``v_max * T + r_agent`` = 2 m/s * 2 s + 0.2 m.
        agent_radius: ``r_agent`` (m), taken off by erosion; the region bounds the centre.
        n_sphere_points: Fibonacci points carrying the objective and ``0 <= A x <= b``.
        sphere_bound: ``b`` (m); default ``R - r_agent`` (the farthest the centre need go).
        coefficient_bound: box ``|x_j| <= h`` (m); default ``4 R``.
        erosion: :class:`Erosion` (geometric by default; radial only for comparison).
        angular_margin: subtract ``margin_scale * d_i * delta_i`` from each free distance,
            ``delta_i`` the angle to the ``margin_neighbours``-th nearest ray. Default scale
            2.5, calibrated on the env's own 1024-ray pattern (benchmarks/env_certificate.py,
            docs/bench/env_certificate/): the smallest of 2, 2.25, 2.5, 2.75, 3 with no
            violation of the 0.25 m promise on 220 clouds from SH-MPC flights in every static
            scenario (seeds 0-1; worst -0.0018 m), and none on 213 held-out clouds (seeds
            2-3; worst -0.016 m); scale 2 left +0.070 m on 5 + 1 clouds. It costs 23 % of
            the volume of scale 2. Another ray pattern needs its own calibration (the same
            script). Scale 2 was the earlier default, from 20 synthetic 1500-ray clouds
            (benchmarks/sh_certificate.py).
        erode_sphere_points: also bound ``A x`` at the sphere points by the geometric free
            distance there (with the median-spacing margin), not only by ``b``.
        solver, method: QP back end; `FitMethod` (None: ``HOT`` with DAQP, the working
            set with PIQP).
        erosion_backend: `Backend` of the tabled erosion (numba or numpy; same result).
        tol: feasibility tolerance of the working-set check and the solvers (m).
    """

    order: int = 4
    radius: float = field(default_factory=radius_of_concern)
    agent_radius: float = 0.2
    n_sphere_points: int = 1000
    sphere_bound: float | None = None
    coefficient_bound: float | None = None
    erosion: Erosion = Erosion.GEOMETRIC
    angular_margin: bool = True
    margin_scale: float = 2.5
    margin_neighbours: int = 4
    erode_sphere_points: bool = True
    solver: QPSolver = QPSolver.DAQP
    method: FitMethod | None = None
    tol: float = 1e-9
    erosion_backend: Backend = Backend.NUMBA
    tables: FitTables = field(default_factory=FitTables, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if int(self.order) != self.order or self.order < 0:
            raise ValueError(f"order must be a non-negative integer, got {self.order}")
        if not self.agent_radius >= 0.0:
            raise ValueError(f"agent_radius must be >= 0 m, got {self.agent_radius}")
        if not self.radius > self.agent_radius:
            raise ValueError(f"radius {self.radius} m must exceed agent_radius")
        if self.n_sphere_points < n_coefficients(self.order):
            raise ValueError(f"n_sphere_points must be >= {n_coefficients(self.order)}")
        if self.sphere_bound is not None and not self.sphere_bound > 0.0:
            raise ValueError(f"sphere_bound must be > 0 m, got {self.sphere_bound}")
        if self.coefficient_bound is not None and not self.coefficient_bound > 0.0:
            raise ValueError(f"coefficient_bound must be > 0, got {self.coefficient_bound}")
        if not self.margin_scale >= 0.0 or self.margin_neighbours < 1:
            raise ValueError("margin_scale must be >= 0 and margin_neighbours >= 1")
        if not 0.0 < self.tol < 1e-3:
            raise ValueError(f"tol must be in (0, 1e-3), got {self.tol}")
        if self.method is None:
            hot = QPSolver(self.solver) is QPSolver.DAQP
            object.__setattr__(self, "method", FitMethod.HOT if hot else FitMethod.WORKING_SET)
        for name, kind in (
            ("erosion", Erosion),
            ("solver", QPSolver),
            ("method", FitMethod),
            ("erosion_backend", Backend),
        ):
            object.__setattr__(self, name, kind(getattr(self, name)))
        if self.method is FitMethod.HOT and self.solver is not QPSolver.DAQP:
            raise ValueError(f"method 'hot' needs solver 'daqp', got {self.solver.value!r}")

    @property
    def cap(self) -> float:
        """Free distance where nothing is measured: ``R - r_agent`` (m)."""
        return float(self.radius - self.agent_radius)

    @property
    def bound(self) -> float:
        """Sphere bound ``b`` (m)."""
        return float(self.cap if self.sphere_bound is None else self.sphere_bound)

    @property
    def lsq(self) -> SphereLSQ:
        """The built-once fixed part of the QP (``A``, ``P``, sphere rows, warm start)."""
        t = self.tables
        if t.lsq is None:
            h = 4.0 * self.radius if self.coefficient_bound is None else self.coefficient_bound
            t.lsq = SphereLSQ(
                self.order, self.n_sphere_points, self.bound, h, self.solver, self.method, self.tol
            )
            t.sphere_index = DirectionIndex(t.lsq.sphere_dirs)
        return t.lsq

    def _pattern(self, dirs: np.ndarray) -> _Pattern:
        """KD-tree, angular spacing and row buckets of a ray pattern, cached while it repeats.

        Two slots: the prepared (or first) pattern stays while an odd scan (e.g. one with
        invalid rays dropped) goes through the second, so it does not evict the tables.
        The pattern is returned to the caller, never left for a later call to read.
        """
        for slot in ("main", "other"):
            cached = getattr(self.tables, slot)
            if cached is not None and cached.index.directions.shape == dirs.shape:
                if np.array_equal(cached.index.directions, dirs):
                    cached.uses += 1
                    return cached
        index = DirectionIndex(dirs)
        spacing = angular_spacing(dirs, k=self.margin_neighbours)
        pat = _Pattern(index, spacing, direction_buckets(dirs))
        setattr(self.tables, "other" if self.tables.main is not None else "main", pat)
        return pat

    def prepare(self, directions: np.ndarray) -> np.ndarray:
        """Build everything that depends only on a fixed ray pattern (unit directions
        ``(n, 3)`` in the sensor frame) now: KD-tree, spacing, buckets, pair tables and basis
        (about 0.1 s), so that the first scans of a control loop do not pay for it.

        Returns a read-only copy of ``directions`` (float64): scans passed with that very
        array (`fit_directions`, `free_distances`) take the prepared fast path (no
        validation of the directions, no pattern look-up); any other array works as before.
        """
        raw = np.array(directions, dtype=np.float64)
        if raw.ndim != 2 or raw.shape[1] != 3:
            raise ValueError(f"directions must have shape (n, 3), got {raw.shape}")
        raw.setflags(write=False)
        u = raw / np.linalg.norm(raw, axis=1, keepdims=True)
        _ = self.lsq
        pat = self._pattern(u)
        pat.uses = max(pat.uses, 1)
        if self.erosion is Erosion.GEOMETRIC:
            self._erode(pat, np.full(u.shape[0], self.radius))
        if pat.basis is None:
            pat.basis = real_sh(self.order, pat.index.directions)
        if np.all(np.isfinite(u)):  # a zero or non-finite direction keeps the checked path
            self.tables.raw, self.tables.raw_pattern = raw, pat
        return raw

    def _erode(self, pat: _Pattern, rg: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Geometric erosion at the rays and (optionally) at the sphere points, both in the
        pattern's frame; from pair tables once the pattern has repeated (a fixed lidar)."""
        r, cap, u = self.agent_radius, self.cap, pat.index.directions
        if pat.uses >= 1 and r > 0.0 and pat.ray_table is None:
            pat.ray_table = NeighbourTable(pat.index, u, TABLE_ALPHA_MAX)
            pat.sphere_table = NeighbourTable(self.tables.sphere_index, u, TABLE_ALPHA_MAX)
        upper = None
        if pat.ray_table is not None:
            erode = _table_erode if self._compiled_erosion() else NeighbourTable.erode
            free = erode(pat.ray_table, rg, r, cap)
            if self.erode_sphere_points:
                upper = erode(pat.sphere_table, rg, r, cap)
            return free, upper
        free = erode_geometric(pat.index, u, rg, r, cap)
        if self.erode_sphere_points:
            upper = erode_geometric(self.tables.sphere_index, u, rg, r, cap)
        return free, upper

    def _compiled_erosion(self) -> bool:
        """Whether the tabled erosion runs compiled (numba asked for and available)."""
        if self.erosion_backend is not Backend.NUMBA:
            return False
        from planners.sh import erosion_kernels

        if erosion_kernels.available():
            return True
        _warn_once(f"numba erosion unavailable, using numpy: {erosion_kernels._KERNEL.error}")
        return False

    def free_distances(
        self, directions: np.ndarray, ranges: np.ndarray, rotation: np.ndarray | None = None
    ) -> FreeDistances:
        """Preprocess one scan: validity, pull-in to ``R``, erosion, angular margin.

        ``directions`` ``(n, 3)`` are the rays in their own (sensor) frame and ``rotation``
        ``(3, 3)`` (default identity) maps that frame to the fit frame (world-aligned).
        Everything here runs in the sensor frame, the sphere points included (erosion is
        rotation invariant), so a fixed lidar pattern keeps its cached KD-tree, spacing,
        buckets and pair tables from scan to scan; ``directions`` of the result are rotated
        to the fit frame, ``sphere_upper`` stays at the sensor-frame sphere points.
        Unknown rays (NaN/inf/negative range, `sh_gym.contract.ray_known`) are dropped.
        """
        return self._preprocess(directions, ranges, rotation)[0]

    def _preprocess(
        self, directions: np.ndarray, ranges: np.ndarray, rotation: np.ndarray | None
    ) -> tuple[FreeDistances, _Pattern]:
        """`free_distances` and the ray pattern (of the valid rays) it ran on."""
        rg = np.asarray(ranges, dtype=np.float64).ravel()
        rot = None if rotation is None else np.asarray(rotation, dtype=np.float64)
        if rot is not None and rot.shape != (3, 3):
            raise ValueError(f"rotation must be (3, 3), got {rot.shape}")
        t = self.tables
        pat = None
        if directions is t.raw and t.raw is not None and rg.size == t.raw.shape[0]:
            # The prepared pattern (read-only, unit, finite): only the ranges need checking.
            known = ray_known(rg)
            if known.all():
                pat = t.raw_pattern
                pat.uses += 1
                u, rg, n_invalid = pat.index.directions, np.minimum(rg, self.radius), 0
        if pat is None:
            u = np.asarray(directions, dtype=np.float64)
            if u.ndim != 2 or u.shape[1] != 3 or u.shape[0] != rg.size:
                raise ValueError(
                    f"need directions (n, 3) and ranges (n,), got {u.shape}, {rg.shape}"
                )
            norm = np.linalg.norm(u, axis=1)
            valid = np.isfinite(norm) & (norm > 0.0) & ray_known(rg)
            u = u[valid] / norm[valid, None]
            rg = np.minimum(rg[valid], self.radius)
            n_invalid = int((~valid).sum())
            _ = self.lsq
            pat = self._pattern(u)
        buckets, upper = None, None
        if self.erosion is Erosion.RADIAL:
            free = erode_radial(rg, self.agent_radius, self.cap)
        else:
            buckets = pat.buckets
            free, upper = self._erode(pat, rg)
        blocked = free <= 0.0
        if self.angular_margin and u.shape[0] > 0:
            free = angular_margin(free, pat.spacing, self.margin_scale)
            if upper is not None:
                upper = angular_margin(upper, pat.median_spacing, self.margin_scale)
        if upper is not None:
            upper = np.clip(upper, 0.0, self.bound)
        u_fit = (u.copy() if u is pat.index.directions else u) if rot is None else u @ rot.T
        pre = FreeDistances(
            u_fit, np.maximum(free, 0.0), blocked, upper, n_invalid, buckets=buckets, ranges=rg
        )
        return pre, pat

    def escape_direction(
        self, pre: FreeDistances, limit: np.ndarray | None = None
    ) -> tuple[np.ndarray | None, float]:
        """Where to back away to when the centre is inside an inflated point (``INFEASIBLE``).

        Candidates are the measured directions ``u`` that do not approach any intruding
        point (``u . p <= 0`` for every hit ``p`` within ``agent_radius``). Each scores
        ``f(u) * min_p(-u . p / |p|)``: the free distance ``f`` once the intruders are ignored
        (how far ``u`` can go) times how directly it leaves the nearest-facing intruder (the
        distance gained from it). ``limit`` (m, one per direction of ``pre``) caps ``f``, e.g.
        at the distance to the flight bounds, so that a direction that leaves them at once
        does not qualify. Returns ``(unit vector in the fit frame, f in m)`` of the best, or
        ``(None, 0.0)`` when no direction qualifies (e.g. surrounded).
        """
        u, rg = pre.directions, pre.ranges
        if rg is None or u.shape[0] == 0:
            return None, 0.0
        intruder = rg <= self.agent_radius
        if not intruder.any():
            return None, 0.0
        cos = u @ u[intruder].T  # cosines to the intruders' directions
        away = np.min(-cos, axis=1)
        ok = away >= 0.0
        if not ok.any():
            return None, 0.0
        rest = np.where(intruder, np.inf, rg)  # ignored: at or beyond the erosion reach
        index = DirectionIndex(u)  # rare path; keeps the pattern cache for the sensor frame
        free = erode_geometric(index, u, rest, self.agent_radius, self.cap)
        if limit is not None:
            free = np.minimum(free, np.asarray(limit, dtype=np.float64).reshape(free.shape))
        score = np.where(ok & (free > 0.0), np.maximum(free, 0.0) * away, -np.inf)
        best = int(np.argmax(score))
        if not np.isfinite(score[best]) or not free[best] > 0.0:
            return None, 0.0
        return u[best].copy(), float(free[best])

    def fit(self, points: np.ndarray) -> SHRegion:
        """Fit an ``(n, 3)`` body-centred cloud (no-hit rays as points at max range)."""
        p = np.asarray(points, dtype=np.float64)
        if p.size == 0:
            p = p.reshape(0, 3)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must have shape (n, 3), got {p.shape}")
        u, rg, valid = split_cloud(p)
        return self._fit(u, rg, int((~valid).sum()))

    def fit_directions(
        self, directions: np.ndarray, ranges: np.ndarray, rotation: np.ndarray | None = None
    ) -> SHRegion:
        """Fit ranges (m) along unit directions ``(n, 3)``; NaN/inf/negative ranges are invalid.

        With ``rotation`` (3, 3), ``directions`` are in the sensor frame (e.g. the lidar's
        fixed body-frame pattern) and the region is fitted in the rotated (world-aligned)
        frame; the same region as ``fit_directions(directions @ rotation.T, ranges)`` up to
        rounding, but the pattern-dependent work is cached across scans.
        """
        return self._fit(directions, ranges, 0, rotation)

    def _fit(
        self,
        directions: np.ndarray,
        ranges: np.ndarray,
        n_bad: int,
        rotation: np.ndarray | None = None,
    ) -> SHRegion:
        t0, c0 = time.perf_counter(), time.thread_time()
        pre, pat = self._preprocess(directions, ranges, rotation)
        t1, c1 = time.perf_counter(), time.thread_time()
        n_invalid = n_bad + pre.n_invalid
        info: dict[str, Any] = {"solver": self.solver.value, "method": self.method.value}
        if pre.directions.shape[0] == 0:
            info["preprocess_ms"] = (t1 - t0) * 1e3
            info["preprocess_cpu_ms"] = (c1 - c0) * 1e3
            return SHRegion.sphere(
                self.order, 0.0, FitStatus.DEGENERATE, n_invalid=n_invalid, info=info, scan=pre
            )
        d = pre.free
        bad = pre.blocked
        upper = pre.sphere_upper
        if upper is not None:
            upper = np.maximum(upper, 0.0)
        status = (
            FitStatus.INFEASIBLE
            if bad.any()
            else (FitStatus.DEGENERATE if n_invalid else FitStatus.OK)
        )
        if bad.any():
            info["preprocess_ms"] = (t1 - t0) * 1e3
            info["preprocess_cpu_ms"] = (c1 - c0) * 1e3
            return SHRegion.sphere(
                self.order,
                0.0,
                status,
                n_invalid=n_invalid,
                n_infeasible=int(bad.sum()),
                info=info,
                scan=pre,
            )
        # The QP runs in the sensor frame (fixed pattern: cached basis, sphere points as
        # eroded there); the solution is then rotated exactly to the fit frame.
        if pat.basis is None:
            pat.basis = real_sh(self.order, pat.index.directions)
        x, rounds = self.lsq.solve(pat.basis, d, upper, pat.buckets)
        if x is not None and rotation is not None:
            x = sh_rotation(self.order, rotation) @ x
        # wall clock and this thread's CPU time (robust to other load) of both parts
        info["preprocess_ms"] = (t1 - t0) * 1e3
        info["preprocess_cpu_ms"] = (c1 - c0) * 1e3
        info["fit_ms"] = (time.perf_counter() - t1) * 1e3
        info["fit_cpu_ms"] = (time.thread_time() - c1) * 1e3
        kw = dict(
            n_invalid=n_invalid,
            n_infeasible=int(bad.sum()),
            iterations=rounds,
            info=info,
            scan=pre,
        )
        if x is None:
            bound = self.bound if upper is None else float(np.min(upper))
            rad = largest_sphere_radius(d, bound)
            return SHRegion.sphere(self.order, rad, FitStatus.SOLVER_FAILED, **kw)
        return SHRegion(x, self.order, status, objective=self.lsq.objective(x), **kw)
