"""The one MPC builder: decision variables, cost, input bounds, samples, parameters.

    minimise   sum_{t=1..N} ||p_t - p_goal||_P^2 + ||u_{t-1}||_Q^2
               + ||p_N - p_goal||_{P_f}^2 + ||v_N||_{V_f}^2
    subject to x_{t+1} = A x_t + B u_t           (exact ZOH discretisation, model.py)
               |u_t| <= v_max                    (per axis or in norm, `InputBound`)
               lb <= g_j(positions, theta_j) <= ub   for every ConstraintFactory j

`positions` are the knots p_1..p_N and `n_intermediate` samples of the exact
continuous trajectory inside each step, so a constraint cannot be cut between
knots. The parameter vector is [x0 (6), goal (3), theta_1, theta_2, ...]: the
problem (and its solver) is built once and re-solved with new numbers.

**Every accepted plan ends at rest** (`TerminalCondition`, default BRAKE): after the
N inputs the plan continues with input 0 (the stop command), under which the model
brakes along a straight segment p(s) = p_N + tau (1 - exp(-s/tau)) v_N that ends at
rest at p_N + tau v_N; `brake_samples` points of that segment (evenly spaced along it,
its end included) are constrained like every other sample. So a plan that satisfies
the constraints is checked end to end, to rest, and the stop the fallback sends when
the plan's inputs run out is part of what was checked. REST instead requires v_N = 0
(the plan stops within the horizon). With `limits` (the controller's
`sh_gym.contract.AccelerationLimits`), the model's acceleration at the start of every
input piece, and of the braking segment, is kept inside the tilt cone
(`planners.mpc.acceleration`): inside it the first-order model holds.

Frames and units: world frame, metres, seconds, m/s.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from planners.config import knob
from planners.mpc import acceleration
from planners.mpc.constraints import ConstraintFactory
from planners.mpc.model import INPUT_DIM, STATE_DIM, LinearModel


class InputBound(str, enum.Enum):
    """How the velocity command is bounded: BOX |u_i| <= v_max per axis (the env
    clips per axis, so this is exactly the reachable set), NORM ||u||_2 <= v_max."""

    BOX = "box"
    NORM = "norm"


class Formulation(str, enum.Enum):
    """CONDENSED: inputs are the only variables (states are affine in them).
    MULTIPLE_SHOOTING: states are variables too, stage-ordered [x0, u0, x1, ..., xN]
    with per-stage constraints, the layout FATROP's structure detection needs."""

    CONDENSED = "condensed"
    MULTIPLE_SHOOTING = "multiple-shooting"


class TerminalCondition(str, enum.Enum):
    """How a plan ends (see the module docstring). BRAKE: a constrained braking segment
    under input 0 after the horizon; REST: v_N = 0; NONE: nothing (the paper's MPC: a
    feasible plan now does not imply one at the next step)."""

    BRAKE = "brake"
    REST = "rest"
    NONE = "none"


def _diag3(value, name: str) -> tuple[float, float, float]:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,))
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be a non-negative scalar or 3 values, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class MPCConfig:
    """MPC settings (the paper's defaults: horizon 2 s, 4 steps, P = Q = I).

    horizon: prediction horizon (s). steps: number of MPC steps N (dt = horizon / N).
    n_intermediate: constrained samples strictly inside each step (0 = knots only).
    position_weight, input_weight: diagonals of P (1/m^2) and Q (s^2/m^2).
    terminal_position_weight, terminal_velocity_weight: diagonals of P_f, V_f (0 = off).
    input_bound: `InputBound`. formulation: `Formulation`.
    terminal: `TerminalCondition`. brake_samples: constrained points on the braking
    segment (BRAKE only; evenly spaced along it, its end at rest included).
    accel_scale: share in (0, 1] of the controller's acceleration envelope the plan may
    use (when the model states one); None: no acceleration constraint.
    """

    horizon: float = knob(2.0, "s", "prediction horizon T (dt = T / steps)")
    steps: int = knob(4, "", "number of MPC steps N")
    n_intermediate: int = knob(3, "", "constrained samples strictly inside each step")
    position_weight: tuple[float, float, float] | float = knob(
        1.0, "1/m^2", "diagonal of the position cost P (scalar or 3 values)"
    )
    input_weight: tuple[float, float, float] | float = knob(
        1.0, "s^2/m^2", "diagonal of the input cost Q (scalar or 3 values)"
    )
    terminal_position_weight: tuple[float, float, float] | float = knob(
        0.0, "1/m^2", "diagonal of the terminal position cost P_f (0 = off)"
    )
    terminal_velocity_weight: tuple[float, float, float] | float = knob(
        0.0, "s^2/m^2", "diagonal of the terminal velocity cost V_f (0 = off)"
    )
    input_bound: InputBound = knob(
        InputBound.BOX, "-", "'box' (per axis, as the env clips) or 'norm'"
    )
    formulation: Formulation = knob(
        Formulation.CONDENSED,
        "-",
        "'condensed' or 'multiple-shooting' (the planner uses the latter with fatrop)",
    )
    terminal: TerminalCondition = knob(
        TerminalCondition.BRAKE, "-", "'brake' (checked braking segment), 'rest' or 'none'"
    )
    brake_samples: int = knob(4, "", "constrained samples on the braking segment")
    accel_scale: float | None = knob(
        acceleration.DEFAULT_SCALE, "-", "share of the tilt-limited acceleration (None: off)"
    )

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "terminal", TerminalCondition(self.terminal))
        except ValueError:
            names = [t.value for t in TerminalCondition]
            raise ValueError(f"terminal must be one of {names}, got {self.terminal!r}") from None
        if int(self.brake_samples) != self.brake_samples or self.brake_samples < 1:
            raise ValueError(
                f"brake_samples must be a positive integer, got {self.brake_samples!r}"
            )
        if self.accel_scale is not None and not (0 < self.accel_scale <= 1):
            raise ValueError(f"accel_scale must be in (0, 1] or None, got {self.accel_scale!r}")
        if not (np.isfinite(self.horizon) and self.horizon > 0):
            raise ValueError(f"horizon must be > 0 s, got {self.horizon!r}")
        if int(self.steps) != self.steps or self.steps < 1:
            raise ValueError(f"steps must be a positive integer, got {self.steps!r}")
        if int(self.n_intermediate) != self.n_intermediate or self.n_intermediate < 0:
            raise ValueError(f"n_intermediate must be an integer >= 0, got {self.n_intermediate!r}")
        for name in (
            "position_weight",
            "input_weight",
            "terminal_position_weight",
            "terminal_velocity_weight",
        ):
            object.__setattr__(self, name, _diag3(getattr(self, name), name))
        object.__setattr__(self, "input_bound", InputBound(self.input_bound))
        object.__setattr__(self, "formulation", Formulation(self.formulation))

    @property
    def dt(self) -> float:
        """MPC step length (s)."""
        return self.horizon / self.steps

    @property
    def n_brake(self) -> int:
        """Constrained samples on the braking segment (0 unless terminal is BRAKE)."""
        return int(self.brake_samples) if self.terminal is TerminalCondition.BRAKE else 0

    @property
    def n_samples(self) -> int:
        """Constrained positions per plan: intermediates and knots, then the braking segment."""
        return self.steps * (self.n_intermediate + 1) + self.n_brake

    def brake_fractions(self) -> np.ndarray:
        """Where the braking samples sit along the segment p_N -> p_N + tau v_N (fractions)."""
        return np.arange(1, self.n_brake + 1) / max(self.n_brake, 1)


@dataclass
class MPCProblem:
    """A built MPC: the NLP for a solver plus the maps the planner needs.

    nlp: {"x", "p", "f", "g"} SX for `casadi.nlpsol`. lbx/ubx, lbg/ubg: bounds.
    n_w, n_p: sizes. factory_slices: each factory's slice of the parameter vector.
    inputs_of: Function w -> U (3, N). positions_of: Function (w, p) -> (3, M) samples.
    check: Function (positions (3, M), p) -> factory constraint values, with bounds
    check_lb/check_ub (the same constraints the NLP holds, for re-checking a plan).
    stage_of_w: stage index of each variable (multiple shooting; zeros otherwise).
    row_factory: for each row of g, the index of the factory it belongs to (-1: the
    model's own rows: dynamics, input norm, rest, acceleration).
    """

    config: MPCConfig
    model: LinearModel
    v_max: float
    factories: tuple
    nlp: dict
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    n_w: int
    n_p: int
    factory_slices: tuple
    inputs_of: ca.Function
    positions_of: ca.Function
    check: ca.Function
    check_lb: np.ndarray
    check_ub: np.ndarray
    sample_times: np.ndarray
    stage_of_w: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    row_factory: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    def kept_indices(self, dropped: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """(parameter indices, g row indices) that remain when the factories at indices
        `dropped` are left out: the same problem built without them has exactly these
        parameters and rows, in this order (building keeps the relative order of rows)."""
        drop = {int(i) for i in dropped}
        keep_p = np.ones(self.n_p, dtype=bool)
        for i in drop:
            keep_p[self.factory_slices[i]] = False
        keep_g = ~np.isin(self.row_factory, sorted(drop))
        return np.flatnonzero(keep_p), np.flatnonzero(keep_g)

    def sample_positions(self, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """World positions (n_samples, 3) of every constrained sample for inputs (N, 3) from
        x0 (6,): the horizon's samples, then the braking segment's (numpy, no solve)."""
        inputs = np.asarray(inputs, dtype=float).reshape(self.config.steps, INPUT_DIM)
        horizon = self.model.sample_positions(x0, inputs)
        xN = self.model.rollout(x0, inputs)[-1]
        return np.vstack([horizon, brake_positions(xN, self.model.tau, self.config)])

    def inputs_array(self, w: np.ndarray) -> np.ndarray:
        """Inputs (N, 3) m/s of the decision vector w (n_w,): `inputs_of(w).T` as numpy
        indexing (the inputs are entries of w), without a CasADi call."""
        idx = self.__dict__.get("_input_idx")
        if idx is None:
            idx = _input_indices(self.config)
            self._input_idx = idx  # cached: the layout is fixed at build time
        return np.asarray(w, dtype=float)[idx].reshape(self.config.steps, INPUT_DIM)

    def parameters(
        self, x0: np.ndarray, goal: np.ndarray, thetas: Sequence[np.ndarray]
    ) -> np.ndarray:
        """The numeric parameter vector from the state, goal and each factory's parameters."""
        if len(thetas) != len(self.factories):
            raise ValueError(
                f"need {len(self.factories)} factory parameter vectors, got {len(thetas)}"
            )
        parts = [np.asarray(x0, float).reshape(STATE_DIM), np.asarray(goal, float).reshape(3)]
        for f, th in zip(self.factories, thetas, strict=True):
            th = np.asarray(th, dtype=float).reshape(-1)
            if th.shape != (f.n_parameters,):
                raise ValueError(
                    f"factory {f.name!r} wants {f.n_parameters} parameters, got {th.shape}"
                )
            parts.append(th)
        return np.concatenate(parts)

    def initial_guess(self, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Decision vector w for inputs (N, 3) from x0 (states rolled out if they are variables)."""
        inputs = np.asarray(inputs, dtype=float).reshape(self.config.steps, INPUT_DIM)
        if self.config.formulation is Formulation.CONDENSED:
            return inputs.reshape(-1)
        xs = self.model.rollout(x0, inputs)
        parts = []
        for t in range(self.config.steps):
            parts += [xs[t], inputs[t]]
        parts.append(xs[-1])
        return np.concatenate(parts)


def brake_positions(x_end: np.ndarray, tau: float, config: MPCConfig) -> np.ndarray:
    """Positions (n_brake, 3) on the braking segment from state x_end (6,) under input 0."""
    x_end = np.asarray(x_end, dtype=float).reshape(STATE_DIM)
    f = config.brake_fractions()
    return x_end[None, :3] + (f[:, None] * tau) * x_end[None, 3:6]


def brake_times(tau: float, config: MPCConfig) -> np.ndarray:
    """Times (s, after the horizon's end) of the braking samples; the segment's end (rest,
    reached asymptotically) is given horizon + 10 tau as a finite stand-in."""
    f = np.minimum(config.brake_fractions(), 1.0 - np.exp(-10.0))
    return -tau * np.log1p(-f)


def build_problem(
    model: LinearModel,
    config: MPCConfig,
    factories: Sequence[ConstraintFactory],
    v_max: float,
    limits=None,
) -> MPCProblem:
    """Build the MPC once. `model` must use dt = config.dt and the samples config asks for.
    limits: the controller's `AccelerationLimits` (None: no acceleration constraint)."""
    if abs(model.dt - config.dt) > 1e-12:
        raise ValueError(f"model dt {model.dt} s differs from the MPC step {config.dt} s")
    if len(model.fractions) != config.n_intermediate:
        raise ValueError(
            f"model has {len(model.fractions)} intermediate samples, "
            f"config asks {config.n_intermediate}"
        )
    if not (np.isfinite(v_max) and v_max > 0):
        raise ValueError(f"v_max must be > 0 m/s, got {v_max!r}")
    factories = tuple(factories)
    for f in factories:
        if not isinstance(f, ConstraintFactory):
            raise ValueError(f"{f!r} does not implement ConstraintFactory")
    N, m = config.steps, config.n_intermediate
    ms = config.formulation is Formulation.MULTIPLE_SHOOTING

    # Parameters.
    x0 = ca.SX.sym("x0", STATE_DIM)
    goal = ca.SX.sym("goal", 3)
    thetas, slices, offset = [], [], STATE_DIM + 3
    for f in factories:
        thetas.append(ca.SX.sym(f"theta_{f.name}", f.n_parameters))
        slices.append(slice(offset, offset + f.n_parameters))
        offset += f.n_parameters
    p = ca.vertcat(x0, goal, *thetas)

    # Variables and states.
    U = [ca.SX.sym(f"u{t}", INPUT_DIM) for t in range(N)]
    if ms:
        X = [ca.SX.sym(f"x{t}", STATE_DIM) for t in range(N + 1)]
        w_parts = []
        for t in range(N):
            w_parts += [X[t], U[t]]
        w_parts.append(X[N])
        stage_of_w = np.concatenate(
            [np.full(STATE_DIM + INPUT_DIM, t) for t in range(N)] + [np.full(STATE_DIM, N)]
        )
    else:
        X = [x0]
        for t in range(N):
            X.append(model.A @ X[t] + model.B @ U[t])
        w_parts = list(U)
        stage_of_w = np.repeat(np.arange(N), INPUT_DIM)
    w = ca.vertcat(*w_parts)

    # Samples in time order: intermediates of step t, then knot t + 1.
    cols, col_stage = [], []
    for t in range(N):
        for i in range(m):
            cols.append((model.A_mid[i] @ X[t] + model.B_mid[i] @ U[t])[0:3])
            col_stage.append(t)
        cols.append(X[t + 1][0:3])
        col_stage.append(t + 1)
    tau = model.tau
    for f in config.brake_fractions()[: config.n_brake]:
        cols.append(X[N][0:3] + (f * tau) * X[N][3:6])
        col_stage.append(N)
    positions = ca.horzcat(*cols)
    sample_times = np.concatenate([model.sample_times(N), N * model.dt + brake_times(tau, config)])

    # Cost.
    P, Q = np.diag(config.position_weight), np.diag(config.input_weight)
    Pf, Vf = np.diag(config.terminal_position_weight), np.diag(config.terminal_velocity_weight)
    cost = 0
    for t in range(N):
        e = X[t + 1][0:3] - goal
        cost += ca.bilin(P, e, e) + ca.bilin(Q, U[t], U[t])
    eN, vN = X[N][0:3] - goal, X[N][3:6]
    cost += ca.bilin(Pf, eN, eN) + ca.bilin(Vf, vN, vN)

    # Factory constraints, built once on free symbols so the same Function can re-check a plan.
    pos_sym = ca.SX.sym("pos", 3, config.n_samples)
    blocks = [f.build(pos_sym, sample_times, th) for f, th in zip(factories, thetas, strict=True)]
    g_fac = ca.vertcat(*[b.expr for b in blocks]) if blocks else ca.SX(0, 1)
    check_lb = np.concatenate([b.lb for b in blocks]) if blocks else np.zeros(0)
    check_ub = np.concatenate([b.ub for b in blocks]) if blocks else np.zeros(0)
    check = ca.Function("check", [pos_sym, p], [g_fac], ["positions", "p"], ["g"])

    # Rows keyed by (stage, rank): initial condition 0, path constraints 1, dynamics 2.
    g_rows, lbg, ubg, g_key, g_fac_of = [], [], [], [], []

    def add(expr, lb, ub, stage, rank, factory=-1):
        g_rows.append(expr)
        lbg.append(np.broadcast_to(lb, expr.shape[0]).astype(float))
        ubg.append(np.broadcast_to(ub, expr.shape[0]).astype(float))
        g_key.append((int(stage), rank))
        g_fac_of.append(int(factory))

    if ms:
        add(X[0] - x0, 0.0, 0.0, 0, 0)
        for t in range(N):
            add((model.A @ X[t] + model.B @ U[t]) - X[t + 1], 0.0, 0.0, t, 2)
    if config.input_bound is InputBound.NORM:
        for t in range(N):
            add(ca.sumsqr(U[t]), -np.inf, v_max**2, t, 1)
    if config.terminal is TerminalCondition.REST:
        add(X[N][3:6], 0.0, 0.0, N, 1)
    if limits is not None and config.accel_scale is not None:
        pieces = [
            (acceleration.model_acceleration(U[t], X[t][3:6], model.k, tau), t) for t in range(N)
        ]
        if config.terminal is TerminalCondition.BRAKE:
            pieces.append((-X[N][3:6] / tau, N))  # the braking segment starts here
        for a, t in pieces:
            expr, lb, ub = acceleration.cone_rows(a, limits, config.accel_scale)
            add(expr, lb, ub, t, 1)
    g_all = check(positions, p) if g_fac.shape[0] else ca.SX(0, 1)
    if g_all.shape[0]:
        # Stage of each factory row = the latest stage it depends on (for stage ordering).
        jac = ca.jacobian(g_all, w).sparsity()
        rows, colsj = np.array(jac.get_triplet()[0]), np.array(jac.get_triplet()[1])
        row_stage = np.zeros(g_all.shape[0], dtype=int)
        np.maximum.at(row_stage, rows, stage_of_w[colsj])
        row_owner = np.repeat(np.arange(len(blocks)), [b.lb.size for b in blocks])
        for r in range(g_all.shape[0]):
            add(g_all[r], check_lb[r], check_ub[r], row_stage[r], 1, row_owner[r])
    if ms and g_rows:
        order = sorted(range(len(g_rows)), key=lambda i: g_key[i])  # stable
        g_rows = [g_rows[i] for i in order]
        lbg = [lbg[i] for i in order]
        ubg = [ubg[i] for i in order]
        g_fac_of = [g_fac_of[i] for i in order]
    g = ca.vertcat(*g_rows) if g_rows else ca.SX(0, 1)

    n_w = int(w.shape[0])
    lbx, ubx = np.full(n_w, -np.inf), np.full(n_w, np.inf)
    if config.input_bound is InputBound.BOX:
        u_idx = _input_indices(config)
        lbx[u_idx], ubx[u_idx] = -v_max, v_max

    return MPCProblem(
        config=config,
        model=model,
        v_max=float(v_max),
        factories=factories,
        nlp={"x": w, "p": p, "f": cost, "g": g},
        lbx=lbx,
        ubx=ubx,
        lbg=np.concatenate(lbg) if lbg else np.zeros(0),
        ubg=np.concatenate(ubg) if ubg else np.zeros(0),
        n_w=n_w,
        n_p=int(p.shape[0]),
        factory_slices=tuple(slices),
        inputs_of=ca.Function("inputs_of", [w], [ca.horzcat(*U)]),
        positions_of=ca.Function("positions_of", [w, p], [positions]),
        check=check,
        check_lb=check_lb,
        check_ub=check_ub,
        sample_times=sample_times,
        stage_of_w=stage_of_w,
        row_factory=np.repeat(
            np.array(g_fac_of, dtype=int), [int(r.shape[0]) for r in g_rows]
        ).astype(int),
    )


def _input_indices(config: MPCConfig) -> np.ndarray:
    """Indices of the inputs inside w."""
    N = config.steps
    if config.formulation is Formulation.CONDENSED:
        return np.arange(N * INPUT_DIM)
    stride = STATE_DIM + INPUT_DIM
    return np.concatenate([t * stride + STATE_DIM + np.arange(INPUT_DIM) for t in range(N)])
