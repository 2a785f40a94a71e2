"""Solver choice for the MPC: built once per planner, re-solved with parameters.

- SQP: CasADi `sqpmethod` with the `qrqp` active-set QP, exact Hessian
  (regularised to stay convex), warm-started primal and dual. The default.
- SQP_QPOASES: the same SQP with qpOASES as QP solver (no convexification;
  qpOASES copes with indefinite Hessians), markedly more robust here.
- IPOPT: interior point; slower per step here but robust. Also the fallback
  `MPCSolver` tries when the primary solver fails.
- FATROP: structure-exploiting interior point, where the CasADi build has it;
  needs `Formulation.MULTIPLE_SHOOTING` (stage-ordered variables). Experimental:
  with CasADi 3.8.2 its automatic structure detection rejects this layout
  ("specified structure of A does not correspond ..."), so building raises.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import io
import os
import sys
import time
import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planners.clib import libc
from planners.config import knob
from planners.mpc.compiled import Compile, solver_library
from planners.mpc.prepared import PreparedCall, plan_check_function
from planners.mpc.problem import Formulation, MPCProblem


class SolverKind(str, enum.Enum):
    SQP = "sqp"  # sqpmethod + qrqp
    SQP_QPOASES = "sqp-qpoases"  # sqpmethod + qpOASES (handles indefinite QP Hessians)
    IPOPT = "ipopt"
    FATROP = "fatrop"


@dataclass(frozen=True)
class SolverConfig:
    """Solver settings.

    kind: primary `SolverKind`. fallback_ipopt: retry with Ipopt when the primary fails.
    max_iter: iteration cap of the primary solver (SQP iterations / IP iterations).
    fallback_max_iter: Ipopt's cap when used as fallback. tol: feasibility tolerance
    (constraint units, m or m^2) for accepting a returned point.
    max_iter_ls: SQP line-search iterations per step (CasADi's default 3 halts the
    backtracking at 0.8^3 of a step; with the SH constraint's indefinite Hessian that
    left 2-17 % of steps stuck at max_iter, 20 cut it to under 4 %).
    retry_cold: when a warm-started SQP solve fails, retry it once without the dual
    warm start (stale multipliers from the previous region can make the QP steps
    ascent directions), with `retry_max_iter` iterations, before Ipopt.
    rebuild_after: rebuild the primary (and retry) solver after this many consecutive
    primary failures (0 = never). qpOASES hot-starts each QP from the last one, and after
    an infeasible QP it can stay broken for every later call ("unable to perform
    homotopy as previous QP is not solved"): seen on Forest seed 43, where the primary
    then failed on every step of the following episodes while a freshly built copy
    solved them. A rebuild costs about 0.06 s, once.
    compiled: the problem's functions (objective, constraints, Jacobian, Hessian) as C,
    generated and compiled with gcc at first use and cached on disk by content
    (`planners.mpc.compiled`), for every solver built here: the same algorithms (qpOASES,
    Ipopt) on the same numbers, about 1.3 times faster per solve. 'background' (the
    default) solves interpreted until the library is built (gcc, once per problem and
    machine: about 40 s of one core's CPU time for SH-MPC's three libraries; processes
    sharing the cache build each library once, the others wait for it) and swaps at the
    next episode start (`MPCSolver.refresh`, called by the planner's `reset`), never in
    the middle of an episode; 'blocking' builds first (benchmarks); 'off' is the
    interpreted path. Without a C compiler: one RuntimeWarning, interpreted.
    `SH_GYM_BACKGROUND_COMPILE=0` turns 'background' into 'off' (the test suite sets it).
    prepared_calls: the solvers called on numpy buffers allocated once
    (`planners.mpc.prepared.PreparedCall`, no DM conversions per call), and the check of a
    returned point (independent of the solver's own report: the largest bound or
    constraint violation of [w, g(w, p)], inf if any entry is not finite) fused with the
    plan's sample positions into one compiled call (`plan_check`): the same numbers, about
    0.2 ms less per step. False: dict calls, a g call and numpy reductions (the path
    before issue 21's third pass).
    drop_vacuous: solve without the rows of constraint factories that say their rows are
    vacuous this step (`vacuous(params)`: every row is 0 >= 0 with zero gradient, e.g.
    the moving-track constraint while no moving track is held), on a second solver built
    for the problem without those factories (`MPCSolver.attach_reduced`): the same
    solution, without the QP rows that cannot bind; the returned duals are those of the
    full problem (0 on the dropped rows). False: always the full problem (the path before
    issue 21's fourth pass).
    """

    kind: SolverKind = knob(
        SolverKind.SQP_QPOASES,
        "-",
        "primary solver: 'sqp-qpoases' (sqpmethod + qpOASES), 'sqp' (+ qrqp), 'ipopt', 'fatrop'",
    )
    fallback_ipopt: bool = knob(True, "-", "retry a failed primary solve with Ipopt")
    max_iter: int = knob(30, "", "iteration cap of the primary solver")
    fallback_max_iter: int = knob(100, "", "Ipopt's iteration cap as the fallback")
    tol: float = knob(
        1e-4, "m or m^2", "feasibility tolerance for accepting a solution or a plan tail"
    )
    max_iter_ls: int = knob(20, "", "SQP line-search iterations per step")
    retry_cold: bool = knob(True, "-", "retry a failed warm-started SQP solve without duals")
    retry_max_iter: int = knob(20, "", "iteration cap of the cold retry")
    rebuild_after: int = knob(
        3, "", "rebuild the primary solver after this many consecutive failures (0 = never)"
    )
    prepared_calls: bool = knob(
        True,
        "-",
        "solvers on prepared numpy buffers and the plan check as one compiled call "
        "(False: dict calls, a g call and numpy reductions)",
    )
    drop_vacuous: bool = knob(
        True,
        "-",
        "solve without the rows of factories that are vacuous this step (no moving track "
        "held); False: always the full problem",
    )
    compiled: Compile = knob(
        Compile.BACKGROUND,
        "-",
        "MPC functions as compiled C: 'off' (interpreted), 'background' (swap in when "
        "built), 'blocking'",
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", SolverKind(self.kind))
        object.__setattr__(self, "compiled", _compile_mode(self.compiled))
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ValueError(f"max_iter must be a positive integer, got {self.max_iter!r}")
        if int(self.fallback_max_iter) != self.fallback_max_iter or self.fallback_max_iter < 1:
            raise ValueError(
                f"fallback_max_iter must be a positive integer, got {self.fallback_max_iter!r}"
            )
        for name in ("max_iter_ls", "retry_max_iter"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if int(self.rebuild_after) != self.rebuild_after or self.rebuild_after < 0:
            raise ValueError(f"rebuild_after must be an integer >= 0, got {self.rebuild_after!r}")
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"tol must be > 0, got {self.tol!r}")


def _compile_mode(value) -> Compile:
    if isinstance(value, bool):  # True / False read as blocking / off
        return Compile.BLOCKING if value else Compile.OFF
    try:
        return Compile(value)
    except ValueError:
        raise ValueError(
            f"solver.compiled must be one of {[c.value for c in Compile]}, got {value!r}"
        ) from None


def available_kinds() -> list[SolverKind]:
    """Solver kinds this CasADi build has."""
    names = {
        SolverKind.SQP: "sqpmethod",
        SolverKind.SQP_QPOASES: "sqpmethod",
        SolverKind.IPOPT: "ipopt",
        SolverKind.FATROP: "fatrop",
    }
    return [k for k, n in names.items() if ca.has_nlpsol(n)]


@contextlib.contextmanager
def _stdout_silenced():
    """Drop what is printed to stdout meanwhile: through Python's `sys.stdout` (where
    CasADi's Python binding sends its C++ messages) and through file descriptor 1.

    printLevel "none" does not stop qpOASES printing its licence banner when a solver is
    built, twice per build, which floods sweep and soak logs. Errors still raise (CasADi
    puts the message in the exception). Where fd 1 cannot be redirected, only the Python
    stream is silenced.
    """
    with contextlib.suppress(AttributeError, ValueError, OSError):
        sys.stdout.flush()  # what was printed before still goes out, not into /dev/null
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            saved = os.dup(1)
        except OSError:
            yield
            return
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
            yield
        finally:
            c = libc()
            if c is not None:
                c.fflush(None)  # C's buffered output must land in /dev/null, not later
            os.dup2(saved, 1)
            os.close(saved)
            os.close(devnull)


def make_nlpsol(
    problem: MPCProblem,
    kind: SolverKind,
    max_iter: int,
    max_iter_ls: int = 20,
    oracle: ca.Function | None = None,
) -> ca.Function:
    """A CasADi nlpsol for `problem`, quiet, with `max_iter` iterations (and, for the SQP
    kinds, `max_iter_ls` line-search iterations). oracle: the problem as an external
    Function whose library holds the solver's derivative functions compiled
    (`planners.mpc.compiled`); None: CasADi's interpreted SX functions."""
    kind = SolverKind(kind)
    return _nlpsol(problem, problem.nlp if oracle is None else oracle, kind, max_iter, max_iter_ls)


def _nlpsol(problem: MPCProblem, nlp, kind: SolverKind, max_iter: int, max_iter_ls: int):
    """The nlpsol of `kind` over `nlp` (the SX dict, or an external `nlp` Function)."""
    if kind in (SolverKind.SQP, SolverKind.SQP_QPOASES):
        sqp = {
            "hessian_approximation": "exact",
            "max_iter": int(max_iter),
            "max_iter_ls": int(max_iter_ls),
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "print_time": False,
            "error_on_fail": False,
        }
        if kind is SolverKind.SQP:
            qp = {
                "qpsol": "qrqp",
                "qpsol_options": {
                    "print_iter": False,
                    "print_header": False,
                    "error_on_fail": False,
                },
                "convexify_strategy": "regularize",
            }
            return ca.nlpsol("mpc_sqp", "sqpmethod", nlp, {**sqp, **qp})
        qp = {"qpsol": "qpoases", "qpsol_options": {"printLevel": "none", "error_on_fail": False}}
        with _stdout_silenced():  # qpOASES prints its licence banner on every build
            return ca.nlpsol("mpc_sqp_qpoases", "sqpmethod", nlp, {**sqp, **qp})
    if kind is SolverKind.IPOPT:
        opts = {
            "ipopt": {
                "print_level": 0,
                "max_iter": int(max_iter),
                "sb": "yes",
                "tol": 1e-8,
                "warm_start_init_point": "yes",
                "mu_init": 1e-3,
            },
            "print_time": False,
            "error_on_fail": False,
        }
        return ca.nlpsol("mpc_ipopt", "ipopt", nlp, opts)
    if kind is SolverKind.FATROP:
        if problem.config.formulation is not Formulation.MULTIPLE_SHOOTING:
            raise ValueError("FATROP needs MPCConfig(formulation='multiple-shooting')")
        opts = {
            "structure_detection": "auto",
            "equality": [bool(lb == ub) for lb, ub in zip(problem.lbg, problem.ubg, strict=True)],
            "fatrop": {"print_level": 0, "max_iter": int(max_iter)},
            "print_time": False,
            "error_on_fail": False,
        }
        return ca.nlpsol("mpc_fatrop", "fatrop", nlp, opts)
    raise ValueError(f"unknown solver kind {kind!r}")


@dataclass
class SolveResult:
    """One solve: w (n_w,), duals, status text, success (converged and feasible), iterations,
    violation (m or m^2, the independent check), time (ms); positions: the plan's sample
    positions (M, 3) world (m) where the fused check computed them, else None."""

    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    status: str
    success: bool
    iterations: int
    violation: float
    solver: str
    time_ms: float
    positions: np.ndarray | None = None


class MPCSolver:
    """The primary solver (and the Ipopt fallback), built once; `solve` re-solves.

    With `config.compiled` (not 'off') the solvers start on CasADi's interpreted
    functions and switch to the compiled library (`planners.mpc.compiled`) in the first
    `refresh()` after it is ready ('blocking', or a library already in the cache: at
    once, in `__init__`); `compiled_roles` lists what switched. Switching builds fresh
    solvers (qpOASES keeps hot-start state from solve to solve), so it waits for
    `refresh()`, which the planners call at episode start: within an episode the solver
    never changes, whenever gcc finishes.

    screen: None, or a callable (p, w0) -> bool that is True only when no point within
    `tol` of the constraints exists for parameters p (e.g. `planners.sfc.feasibility`'s LP
    relaxation of a convex problem); after a failed primary solve it runs first, and True
    skips the retry and Ipopt (they cannot succeed) and ends the attempts with one whose
    solver is "screen".
    """

    def __init__(self, problem: MPCProblem, config: SolverConfig) -> None:
        self.problem = problem
        self.config = config
        self._oracle: dict[str, ca.Function] = {}
        self._build_primary()
        self.fallback = None
        if config.fallback_ipopt:
            self.fallback = make_nlpsol(problem, SolverKind.IPOPT, config.fallback_max_iter)
        self._g = ca.Function("g", [problem.nlp["x"], problem.nlp["p"]], [problem.nlp["g"]])
        self._check = plan_check_function(problem) if config.prepared_calls else None
        self._n_z = problem.n_w + problem.lbg.size
        self.n_builds = 1  # primary builds; more only after `rebuild_after` failures in a row
        self._failures = 0
        self._bounds = {k: ca.DM(getattr(problem, k)) for k in ("lbx", "ubx", "lbg", "ubg")}
        # [lbx, lbg] and [ubx, ubg]: the violation check is two reductions over [w, g]
        self._lo = np.concatenate([problem.lbx, problem.lbg]).astype(float)
        self._hi = np.concatenate([problem.ubx, problem.ubg]).astype(float)
        self.compiled_roles: list[str] = []
        self.reduced: MPCSolver | None = None  # `attach_reduced`
        self._keep_p = self._keep_g = None
        self.screen = None
        self._pending: list[tuple[str, object]] = []
        mode = config.compiled
        if mode is not Compile.OFF:
            kind = config.kind
            if kind is not SolverKind.FATROP:
                lib = solver_library(f"mpc_{kind.name.lower()}", problem.nlp, self.primary, mode)
                self._pending.append(("primary", lib))
            if self.fallback is not None:
                lib = solver_library("mpc_ipopt", problem.nlp, self.fallback, mode)
                self._pending.append(("fallback", lib))
            from planners.mpc.compiled import request

            g = self._g
            self._pending.append(("g", request("mpc_g", [g.serialize()], lambda: [g], mode)))
            if self._check is not None:
                chk = self._check
                lib = request("mpc_check", [chk.serialize()], lambda: [chk], mode)
                self._pending.append(("check", lib))
            self._pending = [(role, lib) for role, lib in self._pending if lib is not None]
            self._swap_compiled()

    def attach_reduced(self, problem: MPCProblem, keep_p, keep_g) -> None:
        """A second primary (and cold-retry) solver for `problem`, this solver's problem
        without some constraint factories, whose parameters and g rows are
        `keep_p`, `keep_g` of this one's (`MPCProblem.kept_indices`); `solve(...,
        reduced=True)` uses it. Its own compiled libraries are requested as this
        solver's are (the same content as a planner built without those factories: one
        cache entry)."""
        keep_p, keep_g = np.asarray(keep_p, dtype=int), np.asarray(keep_g, dtype=int)
        if keep_p.size != problem.n_p or keep_g.size != problem.lbg.size:
            raise ValueError(
                f"reduced problem has {problem.n_p} parameters and {problem.lbg.size} rows; "
                f"the maps keep {keep_p.size} and {keep_g.size}"
            )
        if problem.n_w != self.problem.n_w:
            raise ValueError("a reduced problem must have the same decision variables")
        config = dataclasses.replace(self.config, fallback_ipopt=False)
        self.reduced = MPCSolver(problem, config)
        self._keep_p, self._keep_g = keep_p, keep_g

    def refresh(self) -> None:
        """Switch to the compiled libraries that have become ready (call between episodes:
        the new solvers start without the old ones' hot-start state)."""
        if self._pending:
            self._swap_compiled()
        if self.reduced is not None:
            self.reduced.refresh()

    def _swap_compiled(self) -> None:
        """Switch every solver whose compiled library is ready to it (between solves)."""
        still = []
        for role, lib in self._pending:
            path = lib.path()
            if path is None:
                if not lib.failed():
                    still.append((role, lib))
                continue
            try:
                if role == "g":
                    self._g = ca.external("g", path)
                elif role == "check":
                    self._check = ca.external("plan_check", path)
                    self._prepared.clear()
                elif role == "fallback":
                    oracle = ca.external("nlp", path)
                    self.fallback = make_nlpsol(
                        self.problem, SolverKind.IPOPT, self.config.fallback_max_iter, oracle=oracle
                    )
                    self._prepared.clear()
                else:
                    oracle = ca.external("nlp", path)
                    self._oracle["primary"] = oracle
                    self._build_primary()
            except Exception as exc:  # e.g. the cached file vanished: stay interpreted
                self._oracle.pop("primary", None)
                warnings.warn(
                    f"compiled MPC library {path} unusable ({exc})", RuntimeWarning, stacklevel=2
                )
                continue
            self.compiled_roles.append(role)
        self._pending = still

    def _build_primary(self) -> None:
        config, problem = self.config, self.problem
        # PreparedCalls by id(function), dropped with the functions they were made for
        self._prepared: dict[int, tuple[ca.Function, PreparedCall]] = {}
        oracle = self._oracle.get("primary")
        self.primary = make_nlpsol(
            problem, config.kind, config.max_iter, config.max_iter_ls, oracle=oracle
        )
        self.retry = None
        if config.retry_cold and config.kind in (SolverKind.SQP, SolverKind.SQP_QPOASES):
            self.retry = make_nlpsol(
                problem, config.kind, config.retry_max_iter, config.max_iter_ls, oracle=oracle
            )

    def _violation(self, w: np.ndarray, p: np.ndarray) -> float:
        """Largest bound or constraint violation (>= 0) of w at parameters p; inf if w or
        g(w, p) is not finite."""
        if not np.all(np.isfinite(w)):
            return np.inf
        z = np.concatenate([w, self._g.call([w, p])[0].full().ravel()])
        if not np.all(np.isfinite(z)):
            return np.inf
        return max(float(np.max(self._lo - z)), float(np.max(z - self._hi)), 0.0)

    def _call(self, solver: ca.Function, p, w0, lam_x0, lam_g0):
        """(w, lam_x, lam_g, stats) of one solver call, as fresh arrays."""
        if not self.config.prepared_calls:
            args = {"x0": w0, "p": p, **self._bounds}
            if lam_x0 is not None:
                args["lam_x0"], args["lam_g0"] = lam_x0, lam_g0
            sol = solver(**args)
            out = [np.asarray(sol[k]).ravel() for k in ("x", "lam_x", "lam_g")]
            return (*out, solver.stats())
        entry = self._prepared.get(id(solver))
        if entry is None or entry[0] is not solver:
            with _stdout_silenced():  # a fresh memory: qpOASES prints its banner once more
                entry = (solver, PreparedCall(solver))
            self._prepared[id(solver)] = entry
        call = entry[1]
        pr = self.problem
        res = call(w0, p, pr.lbx, pr.ubx, pr.lbg, pr.ubg, lam_x0, lam_g0)
        return res[0].copy(), res[3].copy(), res[4].copy(), call.stats()

    def _run(self, solver: ca.Function, name: str, p, w0, lam_x0, lam_g0) -> SolveResult:
        pr = self.problem
        t0 = time.perf_counter()
        try:
            w, lam_x, lam_g, stats = self._call(solver, p, w0, lam_x0, lam_g0)
            status = str(stats.get("return_status", "unknown"))
            ok = bool(stats.get("success", False))
            iters = int(stats.get("iter_count", -1))
        except Exception as exc:  # a solver error must never escape the control loop
            w, lam_x, lam_g = np.full(pr.n_w, np.nan), None, None
            status, ok, iters = f"exception: {type(exc).__name__}: {exc}", False, -1
        ms = 1e3 * (time.perf_counter() - t0)
        positions = None
        if self._check is None:
            viol = self._violation(w, p)
        else:
            viol, positions = self._fused_check(w, p)
        success = ok and viol <= self.config.tol
        return SolveResult(w, lam_x, lam_g, status, success, iters, viol, name, ms, positions)

    def _fused_check(self, w: np.ndarray, p: np.ndarray) -> tuple[float, np.ndarray | None]:
        """`_violation` and the sample positions (M, 3) in one call of `plan_check`."""
        if not np.all(np.isfinite(w)):
            return np.inf, None
        entry = self._prepared.get(id(self._check))
        if entry is None or entry[0] is not self._check:
            entry = (self._check, PreparedCall(self._check))
            self._prepared[id(self._check)] = entry
        viol, n_finite, pos = entry[1](w, p)
        if n_finite[0] != self._n_z:
            return np.inf, None
        return float(viol[0]), pos.reshape(-1, 3).copy()

    def solve(
        self, p: np.ndarray, w0: np.ndarray, lam_x0=None, lam_g0=None, reduced: bool = False
    ) -> list[SolveResult]:
        """Primary solve; if it failed, a cold retry (when it had duals), then the Ipopt
        fallback. Returns the attempts in order (the retry's `solver` ends in "-retry").

        reduced: the primary and retry on the attached reduced solver (`attach_reduced`;
        the caller states that the dropped factories' rows are vacuous at p), with p and
        lam_g0 restricted to its parameters and rows and each attempt's lam_g lifted back
        (0 on the dropped rows); the Ipopt fallback still solves the full problem."""
        if reduced and self.reduced is not None:
            return self._solve_reduced(p, w0, lam_x0, lam_g0)
        return self._attempts(p, w0, lam_x0, lam_g0)

    def _attempts(self, p, w0, lam_x0, lam_g0) -> list[SolveResult]:
        """`solve` on this solver's own problem (primary, cold retry, screen, Ipopt)."""
        kind = self.config.kind.value
        attempts = [self._run(self.primary, kind, p, w0, lam_x0, lam_g0)]
        self._failures = 0 if attempts[0].success else self._failures + 1
        if self.config.rebuild_after and self._failures >= self.config.rebuild_after:
            self._build_primary()  # drop a solver stuck in a broken hot-start state
            self.n_builds += 1
            self._failures = 0
            attempts[0].status += " (primary rebuilt)"
        if not attempts[-1].success and self.screen is not None:
            t0 = time.perf_counter()
            if self.screen(p, w0):
                ms = 1e3 * (time.perf_counter() - t0)
                nan = np.full(self.problem.n_w, np.nan)
                attempts.append(
                    SolveResult(nan, None, None, "infeasible", False, 0, np.inf, "screen", ms)
                )
                return attempts
        if not attempts[-1].success and self.retry is not None and lam_x0 is not None:
            attempts.append(self._run(self.retry, f"{kind}-retry", p, w0, None, None))
        if not attempts[-1].success and self.fallback is not None:
            attempts.append(self._run(self.fallback, SolverKind.IPOPT.value, p, w0, None, None))
        return attempts

    def _solve_reduced(self, p, w0, lam_x0, lam_g0) -> list[SolveResult]:
        """`solve(reduced=True)`: see there."""
        p = np.asarray(p, dtype=float)
        lam_g_r = None if lam_g0 is None else np.asarray(lam_g0, dtype=float)[self._keep_g]
        attempts = self.reduced._attempts(p[self._keep_p], w0, lam_x0, lam_g_r)
        for a in attempts:
            if a.lam_g is not None:
                full = np.zeros(self.problem.lbg.size)
                full[self._keep_g] = a.lam_g
                a.lam_g = full
            if a.success:
                # checked again on the full problem: the dropped rows' vacuity is the
                # caller's statement; this check does not take it on trust
                if self._check is None:
                    a.violation = self._violation(a.w, p)
                else:
                    a.violation, a.positions = self._fused_check(a.w, p)
                a.success = a.violation <= self.config.tol
        if not attempts[-1].success and self.fallback is not None:
            attempts.append(self._run(self.fallback, SolverKind.IPOPT.value, p, w0, None, None))
        return attempts
