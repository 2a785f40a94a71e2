"""Constrained least-squares SH fit (the paper's weight equation), solved with PIQP or DAQP.

    min_x ||A x - b||^2   s.t.  0 <= C x <= d   (measured directions, eroded free distances)
                                0 <= A x <= b   (near-uniform sphere points, b = sphere bound)
                                -h <= x <= h    (coefficient box, default h = 4 R)

``A`` (sphere points), ``P = A^T A`` and ``c = -A^T b`` are built once; each cloud changes only
``C`` and ``d``. Most of the ``m + N`` rows are inactive at the optimum, so the default
*working-set* path solves the QP on a small row set, checks every row, adds the violated
ones and repeats. Each reduced QP is a relaxation of the full one, so once its solution is
feasible for all rows it is the full QP's (unique, ``P`` is positive definite) optimum.
The row set starts from the previous cloud's solution (warm start). ``method="full"`` solves
the whole dense QP in one call (the naive reference).
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass

import numpy as np
import piqp

from planners.sh.basis import n_coefficients, real_sh
from planners.sh.sampling import fibonacci_sphere

__all__ = ["QPSolver", "FitMethod", "QPProblem", "solve_qp", "SphereLSQ"]


class QPSolver(enum.Enum):
    """QP back end. PIQP (interior point) is always supported; DAQP (dual active set) is faster."""

    PIQP = "piqp"
    DAQP = "daqp"


class FitMethod(enum.Enum):
    """``HOT``: the full QP in one DAQP workspace per ray pattern, set up once and
    hot-started from the previous scan's active set (`planners.sh.hot_qp`; needs DAQP; the
    default). ``WORKING_SET``: add violated rows in Python rounds until none is left.
    ``FULL``: one dense QP, set up afresh (the naive reference)."""

    HOT = "hot"
    WORKING_SET = "working_set"
    FULL = "full"


@dataclass(frozen=True)
class QPProblem:
    """``min 0.5 x'Px + c'x`` s.t. ``lo <= G x <= hi``, ``-h <= x <= h`` (dense)."""

    P: np.ndarray
    c: np.ndarray
    G: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    h: np.ndarray


def solve_qp(
    prob: QPProblem, solver: QPSolver, tol: float, x0: np.ndarray | None = None
) -> tuple[np.ndarray | None, int]:
    """Solve one dense QP; returns ``(x or None on failure, solver iterations)``."""
    if solver is QPSolver.DAQP:
        import daqp

        n = prob.P.shape[0]
        bu = np.concatenate([prob.h, prob.hi])
        bl = np.concatenate([-prob.h, prob.lo])
        sense = np.zeros(bu.size, dtype=np.int32)
        x, _, flag, info = daqp.solve(
            prob.P,
            prob.c,
            np.ascontiguousarray(prob.G),
            bu,
            bl,
            sense,
            primal_tol=tol * 0.1,
            primal_start=x0,
        )
        ok = flag == 1 and x is not None and x.shape == (n,)
        return (np.asarray(x, dtype=np.float64) if ok else None), int(info.get("iterations", 0))
    s = piqp.DenseSolver()
    s.settings.eps_abs = tol * 0.1
    s.settings.eps_rel = 1e-12
    s.settings.max_iter = 200
    s.setup(
        P=np.asfortranarray(prob.P),
        c=prob.c,
        G=np.asfortranarray(prob.G),
        h_l=prob.lo,
        h_u=prob.hi,
        x_l=-prob.h,
        x_u=prob.h,
    )
    status = s.solve()
    if status != piqp.PIQP_SOLVED:
        return None, int(s.result.info.iter)
    return np.array(s.result.x, dtype=np.float64), int(s.result.info.iter)


class SphereLSQ:
    """The fixed part of the fit for one ``(order, n_sphere_points, sphere_bound, box)``.

    Build once; call :meth:`solve` per cloud with new ``(C, d)``. Keeps the last solution for
    the working-set warm start.
    """

    def __init__(
        self,
        order: int,
        n_sphere_points: int,
        sphere_bound: float,
        coefficient_bound: float,
        solver: QPSolver = QPSolver.DAQP,
        method: FitMethod = FitMethod.WORKING_SET,
        tol: float = 1e-9,
        max_rounds: int = 50,
        near_band: float = 1e-3,
        add_per_round: int = 64,
    ) -> None:
        self.order = order
        self.n_coef = n_coefficients(order)
        self.sphere_dirs = fibonacci_sphere(n_sphere_points)
        self.A = real_sh(order, self.sphere_dirs)
        self.b = np.full(n_sphere_points, float(sphere_bound))
        self.P = self.A.T @ self.A
        self.c = -(self.A.T @ self.b)
        self.bb = float(self.b @ self.b)
        self.h = np.full(self.n_coef, float(coefficient_bound))
        self.solver, self.method = solver, method
        self.tol, self.max_rounds, self.near_band = tol, max_rounds, near_band
        self.add_per_round = add_per_round
        self.x_unconstrained = np.linalg.solve(self.P, -self.c)
        if np.all(np.abs(self.x_unconstrained) <= self.h):
            self.x_box: np.ndarray | None = self.x_unconstrained
        else:
            self.x_box, _ = solve_qp(
                QPProblem(self.P, self.c, np.zeros((0, self.n_coef)), *(np.zeros(0),) * 2, self.h),
                QPSolver.PIQP,
                tol,
            )
        self.x_prev: np.ndarray | None = None
        self.sphere_buckets = direction_buckets(self.sphere_dirs)
        self.hot = None
        if method is FitMethod.HOT:
            if solver is not QPSolver.DAQP:
                raise ValueError(f"method 'hot' needs solver 'daqp', got {solver.value!r}")
            from planners.sh.hot_qp import HotDAQP

            self.hot = HotDAQP(self.P, self.c, self.A, self.h, tol)

    def objective(self, x: np.ndarray) -> float:
        """``||A x - b||^2`` (m^2)."""
        return float(x @ self.P @ x + 2.0 * self.c @ x + self.bb)

    def rows(self, C: np.ndarray, d: np.ndarray, sphere_upper: np.ndarray | None = None):
        """Stacked ``G = [C; A]``, ``lo = 0``, ``hi = [d; b or sphere_upper]``."""
        G = np.concatenate([C, self.A], axis=0)
        hi = np.concatenate([d, self.b if sphere_upper is None else sphere_upper])
        return G, np.zeros(hi.size), hi

    def solve(
        self,
        C: np.ndarray,
        d: np.ndarray,
        sphere_upper: np.ndarray | None = None,
        c_buckets: np.ndarray | None = None,
    ) -> tuple[np.ndarray | None, int]:
        """Coefficients (or None if the solver failed) and working-set rounds used.

        ``c_buckets`` (optional, ``(m,)`` ints) labels each measured row with its nearest
        coarse direction (see :func:`direction_buckets`); it only speeds up convergence.
        """
        if self.hot is not None:
            hi = np.concatenate([d, self.b if sphere_upper is None else sphere_upper])
            x, _ = self.hot.solve(C, hi)
            if x is not None:
                self.x_prev = x
                return x, 1
            # DAQP's workspace could not take this scan: the exact working set instead.
        G, lo, hi = self.rows(C, d, sphere_upper)
        buckets = None
        if c_buckets is not None:
            buckets = np.concatenate([c_buckets, self.sphere_buckets])
        if self.method is FitMethod.FULL:  # (FULL only; HOT falls through to the working set)
            x, _ = solve_qp(QPProblem(self.P, self.c, G, lo, hi, self.h), self.solver, self.tol)
            self.x_prev = x
            return x, 1
        # Warm start: the rows (nearly) active at the previous cloud's solution.
        if self.x_prev is not None:
            g0 = G @ self.x_prev
            work = (g0 > hi - self.near_band) | (g0 < lo + self.near_band)
        else:
            work = np.zeros(hi.size, dtype=bool)
        x0 = self.x_prev
        for rounds in range(1, self.max_rounds + 1):
            idx = np.flatnonzero(work)
            if idx.size == 0:
                x = self.x_box  # the unconstrained minimiser inside the box
            else:
                prob = QPProblem(self.P, self.c, G[idx], lo[idx], hi[idx], self.h)
                x, _ = solve_qp(prob, self.solver, self.tol, x0=x0)
            if x is None:
                self.x_prev = None
                return None, rounds
            g = G @ x
            excess = np.maximum(g - hi, lo - g)
            excess[work] = 0.0
            viol = np.flatnonzero(excess > self.tol)
            if viol.size == 0:
                self.x_prev = x
                return x, rounds
            if buckets is not None:
                # The most violated row of each direction bucket: violated rows cluster
                # around a few directions, and one row per cluster is usually enough.
                order = viol[np.argsort(-excess[viol], kind="stable")]
                _, first = np.unique(buckets[order], return_index=True)
                viol = order[first]
            if viol.size > self.add_per_round:
                top = np.argpartition(excess[viol], -self.add_per_round)[-self.add_per_round :]
                viol = viol[top]
            work[viol] = True
            x0 = x
        self.x_prev = None
        return None, self.max_rounds


def direction_buckets(directions: np.ndarray, n_buckets: int = 64) -> np.ndarray:
    """Index of the nearest of ``n_buckets`` Fibonacci directions, ``(n,)`` ints."""
    from scipy.spatial import cKDTree

    _, i = cKDTree(fibonacci_sphere(n_buckets)).query(directions, k=1)
    return np.asarray(i, dtype=np.intp)


def largest_sphere_radius(d: np.ndarray, bound: float) -> float:
    """Radius of the largest origin-centred sphere inside every ``d_i`` and the bound (m)."""
    return float(max(min(np.min(d) if d.size else bound, bound), 0.0))


def elapsed_ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3
