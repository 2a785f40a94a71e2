"""A cheap, sound infeasibility test for SFC-MPC's problem: an LP relaxation of its constraints.

SFC-MPC's NLP (`planners.mpc.problem` with the polytope and bounds factories) is convex:
the positions are affine in the inputs (condensed), the polytope, bounds, input-box and
vertical-acceleration rows are linear, and the only nonlinear rows are the tilt-cone rows
``scale (g + a_z) tan - |a_xy|_delta >= 0`` (`planners.mpc.acceleration.cone_rows`), a
concave function with a lower bound only. So, linearising every row at a point w_bar,

    linear rows:       g(w) = g(w_bar) + J (w - w_bar)             exactly
    concave rows:      g(w) <= g(w_bar) + J(w_bar) (w - w_bar)      (the tangent lies above)

and every w that satisfies the NLP's constraints satisfies the LP's (the concave rows keep
their lower bound only). If the LP, with every bound relaxed by the solver's acceptance
tolerance, has no solution, no w the planner could accept exists (`MPCSolver` accepts a
point only if its violation is <= ``tol``): the rest of the solver chain (cold retry,
Ipopt) cannot succeed and is skipped, and the checked fallback flies instead. Where the LP
is feasible nothing changes. Where it is not, the chain had been spending 100 Ipopt
iterations (about 0.3 s of CPU, seconds of wall clock under load) to find the same thing.

Units are the constraint rows' own (m for the polytope and bounds rows, m/s^2 for the
acceleration rows, m/s for the inputs). The LP is HiGHS through `scipy.optimize.linprog`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.optimize import linprog

__all__ = ["LinearFeasibility"]

# HiGHS's own primal feasibility tolerance is 1e-7; the relaxation adds this beyond `tol`
# so that a point HiGHS rounds away is never one the planner would have accepted.
_SLACK = 1e-6


class LinearFeasibility:
    """The LP relaxation of an MPC problem whose nonlinear rows are concave with a finite
    lower bound and no upper bound (SFC-MPC's: see the module docstring).

    problem: the built `MPCProblem`. tol: the solver's acceptance tolerance
    (`SolverConfig.tol`, constraint units). rounds: most LPs per test (cutting planes on
    the concave rows, see `infeasible`). `infeasible(p, w_bar)` is True only when no
    decision vector meets every constraint to within ``tol`` for the parameters ``p``
    (the linearisation point ``w_bar`` only affects how tight the test is). Raises
    ValueError at construction if a nonlinear row has a finite upper bound or no finite
    lower bound (the relaxation would not be sound there).
    """

    def __init__(self, problem, tol: float, rounds: int = 4) -> None:
        if not (np.isfinite(tol) and tol >= 0):
            raise ValueError(f"tol must be >= 0, got {tol!r}")
        if int(rounds) != rounds or rounds < 1:
            raise ValueError(f"rounds must be a positive integer, got {rounds!r}")
        w, p, g = problem.nlp["x"], problem.nlp["p"], problem.nlp["g"]
        jac = ca.jacobian(g, w)
        # A row is nonlinear iff its Jacobian row depends on w.
        hess = ca.jacobian(ca.vec(jac), w).sparsity()
        nz_rows = np.unique(np.array(hess.get_triplet()[0], dtype=int))
        n_g = int(g.shape[0])
        nonlinear = np.zeros(n_g, dtype=bool)
        nonlinear[nz_rows % n_g] = True  # vec() is column-major: entry = row + n_g * col
        lbg, ubg = np.asarray(problem.lbg, float), np.asarray(problem.ubg, float)
        bad = nonlinear & (np.isfinite(ubg) | ~np.isfinite(lbg))
        if bad.any():
            raise ValueError(
                f"{int(bad.sum())} nonlinear constraint rows have a finite upper bound or no "
                "finite lower bound: the LP relaxation is sound only for concave rows with "
                "a lower bound (SFC-MPC's tilt cone)"
            )
        self.nonlinear = nonlinear
        self.n_w = int(w.shape[0])
        self._f = ca.Function("lin", [w, p], [g, jac])
        margin = float(tol) + _SLACK
        self.lbg = lbg - margin
        self.ubg = np.where(nonlinear, np.inf, ubg + margin)
        self.lbx = np.asarray(problem.lbx, float) - margin
        self.ubx = np.asarray(problem.ubx, float) + margin
        self._bounds = [
            (a if np.isfinite(a) else None, b if np.isfinite(b) else None)
            for a, b in zip(self.lbx, self.ubx, strict=True)
        ]
        self.rounds = int(rounds)
        self.last_status: int | None = None  # linprog's status of the latest LP
        self.last_rounds = 0  # LPs solved in the latest call

    def infeasible(self, p: np.ndarray, w_bar: np.ndarray) -> bool:
        """True iff the LP relaxation has no point (see the class doc); False when it has one
        that meets every constraint (feasible), or when `rounds` cutting planes or HiGHS did
        not decide (then nothing is skipped).

        Kelley's cutting planes: the concave rows are linearised at ``w_bar`` (n_w,), then
        again at each LP solution that violates them, up to ``rounds`` LPs in all; each
        tangent is a valid outer bound, so "infeasible" stays a proof at every round.
        """
        w_bar = np.asarray(w_bar, dtype=float).reshape(self.n_w)
        if not np.all(np.isfinite(w_bar)):
            w_bar = np.zeros(self.n_w)
        self.last_rounds = 0
        g0, J = self._rows(w_bar, p)
        c = g0 - J @ w_bar  # g(w) ~ c + J w (exact on the linear rows)
        lin, nl = ~self.nonlinear, self.nonlinear
        active = np.any(J != 0.0, axis=1)
        const = lin & ~active  # rows that do not depend on w: a fixed value to check
        if np.any((c[const] < self.lbg[const]) | (c[const] > self.ubg[const])):
            self.last_status = 2
            return True
        keep = lin & active
        Jl, cl, lo, hi = J[keep], c[keep], self.lbg[keep], self.ubg[keep]
        up, down = np.isfinite(hi), np.isfinite(lo)
        A_rows = [Jl[up], -Jl[down]]
        b_rows = [hi[up] - cl[up], cl[down] - lo[down]]
        # Concave rows: only c + J w >= lb - margin (the tangent lies above the row).
        A_rows.append(-J[nl])
        b_rows.append(c[nl] - self.lbg[nl])
        for _ in range(self.rounds):
            self.last_rounds += 1
            res = linprog(
                np.zeros(self.n_w),
                A_ub=np.vstack(A_rows),
                b_ub=np.concatenate(b_rows),
                bounds=self._bounds,
                method="highs",
            )
            self.last_status = int(res.status)
            if res.status == 2:  # infeasible (0 solved, 1 iteration limit, 3 unbounded, 4 other)
                return True
            if res.status != 0:
                return False
            w = np.asarray(res.x, dtype=float)
            g, Jw = self._rows(w, p)
            cut = nl & (g < self.lbg)
            if not cut.any():
                return False  # w meets the concave rows too: the problem is feasible
            A_rows.append(-Jw[cut])
            b_rows.append((g - Jw @ w)[cut] - self.lbg[cut])
        return False

    def _rows(self, w: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g, J = self._f(w, p)
        return np.asarray(g, dtype=float).ravel(), np.asarray(ca.densify(J), dtype=float)
