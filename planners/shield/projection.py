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
is returned as is (no solve).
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
    """

    def __init__(self, problem: MPCProblem, max_iterations: int = 10, backoff: float = 1e-3):
        if problem.config.steps != 1 or problem.n_w != INPUT_DIM:
            raise ValueError(
                "the shield's problem must have one condensed step (3 variables), "
                f"got steps={problem.config.steps}, n_w={problem.n_w}"
            )
        self.problem = problem
        self.max_iterations = int(max_iterations)
        self.backoff = float(backoff)
        self.bisections = 30
        w, p, g = problem.nlp["x"], problem.nlp["p"], problem.nlp["g"]
        self._g = ca.Function("shield_g", [w, p], [g])
        self._gj = ca.Function("shield_gj", [w, p], [g, ca.jacobian(g, w)])
        self.lbg, self.ubg = np.asarray(problem.lbg, float), np.asarray(problem.ubg, float)
        self.v_max = float(problem.v_max)

    def violation(self, u: np.ndarray, p: np.ndarray) -> float:
        """Largest violation (m, or the row's unit) of every constraint at command u (3,)
        under parameters p; inf if a value is not finite where a bound is."""
        g = np.asarray(self._g(np.asarray(u, float), p), dtype=float).ravel()
        return self._violation(np.asarray(u, float), g)

    def _violation(self, u: np.ndarray, g: np.ndarray) -> float:
        lo, hi = self.lbg, self.ubg
        with np.errstate(invalid="ignore"):
            below = np.where(np.isfinite(lo), lo - g, 0.0)
            above = np.where(np.isfinite(hi), g - hi, 0.0)
        rows = np.concatenate([below, above])
        rows = np.where(np.isnan(rows), np.inf, rows)
        box = np.abs(u) - self.v_max
        return float(max(np.max(rows, initial=0.0), np.max(box, initial=0.0), 0.0))

    def project(self, u_ref: np.ndarray, p: np.ndarray) -> Projection:
        """The accepted command nearest u_ref (3,) m/s (see the module docstring)."""
        u_ref = np.asarray(u_ref, dtype=float).reshape(INPUT_DIM)
        if not np.all(np.isfinite(u_ref)):
            return Projection(None, "nonfinite", 0, np.inf)
        u = np.clip(u_ref, -self.v_max, self.v_max)
        g, J = self._eval(u, p)
        v = self._violation(u, g)
        if v == 0.0:
            return Projection(u, "pass", 0, 0.0)
        found, status, it, v, last = self._sqp(u, u_ref, p, g, J, v)
        if found is not None:
            return Projection(found, status, it, 0.0)
        return self._line_search(status, it, v, last, p)

    def _sqp(self, u, u_ref, p, g, J, v):
        import daqp

        H = np.eye(INPUT_DIM)
        last = u
        for it in range(1, self.max_iterations + 1):
            # rows whose bound is finite and whose value and gradient are: lo <= g + J d <= hi
            ok = np.isfinite(g) & np.all(np.isfinite(J), axis=1)
            lo = np.where(np.isfinite(self.lbg), self.lbg + self.backoff, -1e30)[ok] - g[ok]
            hi = np.where(np.isfinite(self.ubg), self.ubg - self.backoff, 1e30)[ok] - g[ok]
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
            v = self._violation(u, g)
            if v == 0.0:
                return u, "projected", it, 0.0, u
        return None, "max-iterations", self.max_iterations, v, last

    def _line_search(self, status: str, iterations: int, v: float, target, p) -> Projection:
        """When the SQP found no feasible iterate: the feasible command nearest its last
        iterate on the segment from the stop command 0 (braking now), by bisection; None if
        braking now is itself infeasible (then the caller's checked fallback decides)."""
        zero = np.zeros(INPUT_DIM)
        if self.violation(zero, p) > 0.0:
            return Projection(None, status, iterations, v)
        lo, hi = 0.0, 1.0
        for _ in range(self.bisections):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.violation(mid * target, p) == 0.0 else (lo, mid)
        return Projection(lo * target, f"{status}+line-search", iterations, 0.0)

    def _eval(self, u: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g, J = self._gj(u, p)
        return np.asarray(g, dtype=float).ravel(), np.asarray(J, dtype=float)
