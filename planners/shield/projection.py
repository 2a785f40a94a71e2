"""The shield's QP: the command nearest the policy's whose held-then-braking motion is free.

One decision variable, the velocity command u (3,) m/s (world frame), held for `hold`
seconds and then replaced by 0 (the stop command), under which the closed-loop model
(`planners.mpc.model`, exact) brakes to rest along a straight segment. The constraints
are those of a one-step MPC built by the one MPC builder (`planners.mpc.problem.
build_problem`, steps=1, horizon=hold) from the same factories SH-MPC uses: the SH
star-convex constraint at every sample of the hold and of the braking segment
(`planners.mpc.sh_constraint.SHConstraint`), the env's bounds, the box |u_i| <= v_max,
and optionally the acceleration cone. So a command the shield accepts carries SH-MPC's
guarantee: its predicted motion, to rest, lies inside the region at every sample.

    minimise ||u - u_ref||^2  subject to  lbg <= g(u; p) <= ubg,  |u_i| <= v_max

g is nonlinear in u (the SH radius of the sample's direction), so the projection is a
short SQP: each iteration solves the QP of g linearised at the iterate (DAQP, 3
variables), aiming `backoff` m inside every row, and the first iterate that satisfies
the exact constraints is accepted. The policy's own command, when it satisfies them,
is returned as is (no solve). When braking now already violates a row by at most
`relax` m (model error has used part of a plan margin), that row only has to be no
worse than under braking, so the drone may fly back out of the margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from planners.mpc.model import INPUT_DIM
from planners.mpc.problem import MPCProblem


@dataclass(frozen=True)
class Projection:
    """The projection's outcome: u (3,) m/s, the accepted command (None if none was
    found); status: "pass" (u_ref already satisfied the constraints), "projected", or why
    it failed ("qp-infeasible", "max-iterations", "nonfinite"); iterations: QPs solved;
    violation (m): the largest constraint violation of u (0 when accepted), of the last
    iterate otherwise."""

    u: np.ndarray | None
    status: str
    iterations: int
    violation: float

    @property
    def success(self) -> bool:
        return self.u is not None


class CommandProjection:
    """The QP of the module docstring on a built one-step problem (`MPCProblem`, steps=1).

    max_iterations: SQP iterations; backoff (m): the linearised rows aim this far inside.
    relax (m): when braking now (u = 0) already violates a row by at most this much (model
    error has used part of the plan margins), that row only has to be no worse than under
    braking (its bound moves to braking's value, never more than `relax`): so a drone that
    drifted a few cm into a margin may still fly back out instead of being held by the
    fallback; the status then ends in "+relaxed". 0: no relaxation.
    """

    def __init__(
        self,
        problem: MPCProblem,
        max_iterations: int = 10,
        backoff: float = 1e-3,
        relax: float = 0.0,
    ):
        if problem.config.steps != 1 or problem.n_w != INPUT_DIM:
            raise ValueError(
                "the shield's problem must have one condensed step (3 variables), "
                f"got steps={problem.config.steps}, n_w={problem.n_w}"
            )
        if not (np.isfinite(relax) and relax >= 0):
            raise ValueError(f"relax must be >= 0 m, got {relax!r}")
        self.problem = problem
        self.max_iterations = int(max_iterations)
        self.backoff = float(backoff)
        self.relax = float(relax)
        self.bisections = 30
        w, p, g = problem.nlp["x"], problem.nlp["p"], problem.nlp["g"]
        self._g = ca.Function("shield_g", [w, p], [g])
        self._gj = ca.Function("shield_gj", [w, p], [g, ca.jacobian(g, w)])
        self.lbg, self.ubg = np.asarray(problem.lbg, float), np.asarray(problem.ubg, float)
        self.v_max = float(problem.v_max)

    def violation(self, u: np.ndarray, p: np.ndarray) -> float:
        """Largest violation (m, or the row's unit) of the problem's own constraints (not
        relaxed) at command u (3,) under parameters p; inf where a value is not finite."""
        u = np.asarray(u, dtype=float)
        return self._violation(u, self._values(u, p), self.lbg, self.ubg)

    def _values(self, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.asarray(self._g(u, p), dtype=float).ravel()

    def _violation(self, u, g, lo, hi) -> float:
        with np.errstate(invalid="ignore"):
            below = np.where(np.isfinite(lo), lo - g, 0.0)
            above = np.where(np.isfinite(hi), g - hi, 0.0)
        rows = np.concatenate([below, above])
        rows = np.where(np.isnan(rows), np.inf, rows)
        box = np.abs(u) - self.v_max
        return float(max(np.max(rows, initial=0.0), np.max(box, initial=0.0), 0.0))

    def _bounds(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """The rows' bounds, relaxed where braking now violates them by at most `relax`."""
        lo, hi = self.lbg, self.ubg
        if self.relax == 0.0:
            return lo, hi, False
        g0 = self._values(np.zeros(INPUT_DIM), p)
        with np.errstate(invalid="ignore"):
            lo_r = np.where(np.isfinite(lo) & np.isfinite(g0), np.minimum(lo, g0), lo)
            hi_r = np.where(np.isfinite(hi) & np.isfinite(g0), np.maximum(hi, g0), hi)
            lo_r = np.where(lo_r >= lo - self.relax, lo_r, lo)
            hi_r = np.where(hi_r <= hi + self.relax, hi_r, hi)
        relaxed = bool(np.any(lo_r < lo) or np.any(hi_r > hi))
        return lo_r, hi_r, relaxed

    def project(self, u_ref: np.ndarray, p: np.ndarray) -> Projection:
        """The accepted command nearest u_ref (3,) m/s (see the module docstring)."""
        u_ref = np.asarray(u_ref, dtype=float).reshape(INPUT_DIM)
        if not np.all(np.isfinite(u_ref)):
            return Projection(None, "nonfinite", 0, np.inf)
        lo, hi, relaxed = self._bounds(p)
        tag = "+relaxed" if relaxed else ""
        u = np.clip(u_ref, -self.v_max, self.v_max)
        g, J = self._eval(u, p)
        v = self._violation(u, g, lo, hi)
        if v == 0.0:
            return Projection(u, "pass" + tag, 0, 0.0)
        found, status, it, v, last = self._sqp(u, u_ref, p, g, J, v, lo, hi)
        if found is not None:
            return Projection(found, status + tag, it, 0.0)
        out = self._line_search(status + tag, it, v, last, p, lo, hi)
        return out

    def _sqp(self, u, u_ref, p, g, J, v, lo_b, hi_b):
        import daqp

        H = np.eye(INPUT_DIM)
        last = u
        for it in range(1, self.max_iterations + 1):
            # rows whose bound is finite and whose value and gradient are: lo <= g + J d <= hi
            ok = np.isfinite(g) & np.all(np.isfinite(J), axis=1)
            # no backoff on relaxed rows: braking's own value is their bound, and pushing an
            # early sample (which the command barely moves) 1 mm in would take a big command
            lo_in = np.where(lo_b < self.lbg, lo_b, lo_b + self.backoff)
            hi_in = np.where(hi_b > self.ubg, hi_b, hi_b - self.backoff)
            lo = np.where(np.isfinite(lo_b), lo_in, -1e30)[ok] - g[ok]
            hi = np.where(np.isfinite(hi_b), hi_in, 1e30)[ok] - g[ok]
            keep = (lo > -1e29) | (hi < 1e29)
            A = np.ascontiguousarray(J[ok][keep], dtype=float)
            bu = np.concatenate([self.v_max - u, hi[keep]])
            bl = np.concatenate([-self.v_max - u, lo[keep]])
            f = u - u_ref  # d/d(step) of 0.5 ||u + step - u_ref||^2
            step, _, flag, _ = daqp.solve(H, f, A, bu, bl, np.zeros(len(bu), dtype=np.intc))
            if flag < 1:
                return None, "qp-infeasible", it, v, last
            u = np.clip(u + np.asarray(step, dtype=float), -self.v_max, self.v_max)
            last = u
            g, J = self._eval(u, p)
            v = self._violation(u, g, lo_b, hi_b)
            if v == 0.0:
                return u, "projected", it, 0.0, u
        return None, "max-iterations", self.max_iterations, v, last

    def _line_search(self, status, iterations, v, target, p, lo, hi) -> Projection:
        """When the SQP found no feasible iterate: the feasible command nearest its last
        iterate on the segment from the stop command 0 (braking now), by bisection; None if
        braking now is itself infeasible (then the caller's checked fallback decides)."""

        def feasible(u):
            return self._violation(u, self._values(u, p), lo, hi) == 0.0

        if not feasible(np.zeros(INPUT_DIM)):
            return Projection(None, status, iterations, v)
        a, b = 0.0, 1.0
        for _ in range(self.bisections):
            mid = 0.5 * (a + b)
            a, b = (mid, b) if feasible(mid * target) else (a, mid)
        return Projection(a * target, f"{status}+line-search", iterations, 0.0)

    def _eval(self, u: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g, J = self._gj(u, p)
        return np.asarray(g, dtype=float).ravel(), np.asarray(J, dtype=float)
