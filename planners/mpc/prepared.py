"""CasADi calls on prepared numpy arrays, and the fused check of a returned plan.

A CasADi `Function` called from Python with numpy arrays converts every input to a `DM`
and every output back (a few microseconds each; an `nlpsol` has 8 inputs and 6 outputs),
which cost SH-MPC about 0.15 ms a step around a 0.5 ms solve. `PreparedCall` evaluates
through `Function.buffer()` instead: the inputs and outputs are numpy arrays allocated
once and handed to CasADi as memory views, so a call copies the new numbers in and
evaluates; the numbers are the same (the same function on the same values). Its memory
object (for `nlpsol`: the solver's hot-start state, qpOASES's included) is the buffer's
own, and `stats()` reads that memory's statistics.

`plan_check_function` is the independent check of a returned point in one Function: the
largest bound or constraint violation of [w, g(w, p)] (what `MPCSolver._violation`
computes with a g call and numpy reductions) and the plan's sample positions (what
`MPCProblem.positions_of` gives), so the planner makes one call where it made two.
Units: the constraints' own (m or m^2); positions world frame, m.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["PreparedCall", "plan_check_function"]


class PreparedCall:
    """`f` evaluated on preallocated dense numpy buffers (see the module docstring).

    `__call__(*inputs)` copies each input into its buffer (None: zeros, CasADi's default
    for an omitted input) and evaluates; it returns the output buffers (views reused by
    the next call: copy what must outlive it), and raises RuntimeError where the
    evaluation fails (CasADi's own error, or a nonzero return code). Raises ValueError if
    an input or output of `f` is not dense. `ret()` is the last evaluation's return code
    (0: success); `stats()` its statistics (for an nlpsol: "success", "iter_count", ...).
    """

    def __init__(self, f: ca.Function) -> None:
        for kind, n, sp in (
            ("input", f.n_in(), f.sparsity_in),
            ("output", f.n_out(), f.sparsity_out),
        ):
            for i in range(n):
                if not sp(i).is_dense():
                    raise ValueError(
                        f"PreparedCall needs dense {kind}s; {f.name()} {kind} {i} is sparse"
                    )
        self.function = f
        self.args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self.res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        self._buf, self._eval = f.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self, *inputs) -> list[np.ndarray]:
        for buf, value in zip(self.args, inputs, strict=True):
            if value is None:
                buf.fill(0.0)
            else:
                buf[:] = np.asarray(value, dtype=float).reshape(-1, order="F")
        self._eval()  # CasADi's errors raise RuntimeError, as a dict call's do
        ret = int(self._buf.ret())
        if ret != 0:  # a dict call raises on a failed evaluation; so does this one
            raise RuntimeError(f"{self.function.name()}: evaluation failed (return code {ret})")
        return self.res

    def ret(self) -> int:
        return int(self._buf.ret())

    def stats(self) -> dict:
        return self._buf.stats()


def plan_check_function(problem) -> ca.Function:
    """CasADi Function (w, p) -> (violation, n_finite, positions (3, M)) for an `MPCProblem`.

    violation: max(0, max(lo - z), max(z - hi)) over z = [w, g(w, p)] and the problem's
    bounds lo = [lbx, lbg], hi = [ubx, ubg] (only finite bounds can be violated, so only
    they are compared); n_finite: how many entries of z are finite (fewer than len(z): the
    violation is to be read as inf); positions: `positions_of(w, p)`."""
    x, p = problem.nlp["x"], problem.nlp["p"]
    z = ca.vertcat(x, problem.nlp["g"])
    lo = np.concatenate([problem.lbx, problem.lbg]).astype(float)
    hi = np.concatenate([problem.ubx, problem.ubg]).astype(float)
    ilo, ihi = np.flatnonzero(np.isfinite(lo)), np.flatnonzero(np.isfinite(hi))
    parts = [ca.SX.zeros(1, 1)]  # 0: the violation is never negative
    if ilo.size:
        parts.append(ca.DM(lo[ilo]) - z[ilo.tolist()])
    if ihi.size:
        parts.append(z[ihi.tolist()] - ca.DM(hi[ihi]))
    viol = ca.mmax(ca.vertcat(*parts))
    n_finite = ca.sum1(ca.fabs(z) < np.inf) if z.shape[0] else ca.SX.zeros(1, 1)
    positions = problem.positions_of(x, p)
    return ca.Function(
        "plan_check", [x, p], [viol, n_finite, positions], ["w", "p"], ["v", "n_finite", "pos"]
    )
