"""Safe fallback when the solvers fail (or the planner raises): fly the last checked plan.

The last accepted plan is a piecewise-constant input sequence U (N, 3) started
at time t_plan (s), followed by input 0 (the stop command), under which the model
brakes to rest; with the MPC's default `TerminalCondition.BRAKE` that braking was
constrained inside the plan's region too, so the whole continuation, to rest, was
checked when the plan was accepted. At time t the remaining plan is U from
t - t_plan on, then 0. `continuation` replays it from the *current* state with the
exact model (horizon samples, then the braking segment), and `choose` re-checks it:

1. against the newest region (this step's constraints), when there is one;
2. else against the region it was accepted in (`Plan.params`): with static
   obstacles that region is still free. The constraint blocks named in `fresh` (those of
   moving obstacles: where they are predicted to be is not a static fact) are taken
   from this step's parameters instead, so only the static part of the older region
   vouches for the plan;
3. else braking now (input 0 from the current state), checked the same two ways;
4. else braking now, unchecked (`checked` = "none" in the record).

Only 4 is an unchecked command. Nothing here raises in the control loop.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from planners.mpc.model import INPUT_DIM, STATE_DIM, transition


class Fallback(str, enum.Enum):
    """Which source produced the command this step."""

    NONE = "none"  # the primary solver's solution
    IPOPT = "ipopt"  # the Ipopt fallback solver's solution
    RETRY = "retry"  # the primary solver again, without the dual warm start
    PLAN_TAIL = "plan-tail"  # the remaining part of the last feasible plan
    STOP = "stop"  # zero velocity command
    ESCAPE = "escape"  # no free region at the centre: back away (planner-specific, no solve)


@dataclass(frozen=True)
class Plan:
    """An accepted plan: inputs (N, 3) m/s, each held dt seconds, from time t_plan (s),
    then 0. params: the MPC parameter vector it was checked against (its region), or None.
    """

    inputs: np.ndarray
    dt: float
    t_plan: float
    params: np.ndarray | None = None

    def input_at(self, t: float) -> np.ndarray:
        """Command (3,) at absolute time t (s); zero after the plan ends."""
        i = int(np.floor((t - self.t_plan) / self.dt + 1e-9))
        if 0 <= i < len(self.inputs):
            return np.array(self.inputs[i], dtype=float)
        return np.zeros(INPUT_DIM)

    def shifted_inputs(self, t: float, n_steps: int) -> np.ndarray:
        """The plan's inputs on a new grid of n_steps x dt starting at t (for warm starts).

        Each new step takes the input active at its start; past the end, the last input.
        """
        # the same float operations as numpy's elementwise floor((t - t_plan) / dt + i + 1e-9)
        # on Python floats: a handful of numbers, where each numpy call costs microseconds
        q, last = (t - self.t_plan) / self.dt, len(self.inputs) - 1
        idx = [min(max(math.floor(q + i + 1e-9), 0), last) for i in range(n_steps)]
        return np.asarray(self.inputs, dtype=float)[idx]


def replay(
    plan: Plan, k: float, tau: float, x0: np.ndarray, t_now: float, sample_times: np.ndarray
) -> np.ndarray:
    """Positions (M, 3) at t_now + sample_times following the plan's remaining inputs from x0.

    Exact for the piecewise-constant inputs (switches at the plan's own step times).
    """
    return replay_states(plan, k, tau, x0, t_now, sample_times)[:, :3]


def replay_states(
    plan: Plan, k: float, tau: float, x0: np.ndarray, t_now: float, sample_times: np.ndarray
) -> np.ndarray:
    """States (M, 6) [p, v] at t_now + sample_times, as `replay`."""
    x0 = np.asarray(x0, dtype=float).reshape(STATE_DIM)
    sample_times = np.asarray(sample_times, dtype=float)
    # Breakpoints: the plan's switch instants after t_now, and every query time.
    switches = plan.t_plan + plan.dt * np.arange(1, len(plan.inputs) + 1) - t_now
    events = np.unique(np.concatenate([switches[switches > 0], sample_times]))
    events = events[events <= sample_times.max() + 1e-12]
    out = np.empty((len(sample_times), STATE_DIM))
    x, t_prev = x0.copy(), 0.0
    for t_ev in events:  # a few dozen events at most
        u = plan.input_at(t_now + 0.5 * (t_prev + t_ev))
        A, B = transition(k, tau, t_ev - t_prev)
        x = A @ x + B @ u
        hit = np.isclose(sample_times, t_ev, atol=1e-12)
        out[hit] = x
        t_prev = t_ev
    return out


def continuation(plan: Plan, problem, x0: np.ndarray, t_now: float) -> np.ndarray:
    """Positions (n_samples, 3) of the plan's continuation from state x0 at t_now, laid out
    as `problem.check` wants them: the horizon's samples, then the braking segment from
    the state at the horizon's end (`planners.mpc.problem.MPCProblem`)."""
    from planners.mpc.problem import brake_positions

    model, cfg = problem.model, problem.config
    n_h = cfg.steps * (cfg.n_intermediate + 1)
    states = replay_states(plan, model.k, model.tau, x0, t_now, problem.sample_times[:n_h])
    return np.vstack([states[:, :3], brake_positions(states[-1], model.tau, cfg)])


def violation(problem, positions: np.ndarray, params: np.ndarray | None) -> float:
    """Largest violation of the factories' constraints at positions (M, 3) under the
    parameter vector `params` (inf if none, or if any value is not finite)."""
    if params is None:
        return np.inf
    g = np.asarray(problem.check(np.asarray(positions).T, params), dtype=float).ravel()
    if not np.all(np.isfinite(g)):
        return np.inf
    return float(
        max(
            np.max(problem.check_lb - g, initial=0.0),
            np.max(g - problem.check_ub, initial=0.0),
        )
    )


@dataclass(frozen=True)
class FallbackChoice:
    """What the fallback sends: command (3,) m/s; fallback (`Fallback` value); checked:
    "newest" / "planning" (the region that passed the re-check) or "none"; the plan it
    flies (a stop is the all-zero plan, kept with the last region; None if unchecked);
    the violation (m) of the check that passed (inf if none);
    the parameter vector of the region that passed (None if none); positions (M, 3)."""

    command: np.ndarray
    fallback: str
    checked: str
    plan: Plan | None
    violation: float
    params: np.ndarray | None
    positions: np.ndarray | None


def _refreshed(problem, old, new, fresh: tuple[str, ...]):
    """`old` with the parameter blocks of the factories named in `fresh` from `new`
    (None when a block is needed and either vector is missing)."""
    if not fresh or old is None:
        return old
    if new is None:
        return None
    out = np.array(old, dtype=float, copy=True)
    for f, sl in zip(problem.factories, problem.factory_slices, strict=True):
        if f.name in fresh:
            out[sl] = np.asarray(new, dtype=float)[sl]
    return out


def choose(
    plan: Plan | None,
    problem,
    x0: np.ndarray,
    t_now: float,
    new_params,
    tol: float,
    fresh: tuple[str, ...] = (),
) -> FallbackChoice:
    """The fallback command at t_now from state x0 (see the module docstring).

    fresh: names of constraint factories whose parameter blocks must be this step's
    (`new_params`) in check 2; without `new_params` check 2 is then skipped."""
    x0 = np.asarray(x0, dtype=float).reshape(STATE_DIM)
    candidates = []
    if plan is not None:
        candidates.append((plan, Fallback.PLAN_TAIL))
    last_region = None if plan is None else plan.params
    stop = Plan(np.zeros((problem.config.steps, INPUT_DIM)), problem.config.dt, t_now, last_region)
    candidates.append((stop, Fallback.STOP))
    for cand, kind in candidates:
        pos = continuation(cand, problem, x0, t_now)
        checks = [
            ("newest", new_params),
            ("planning", _refreshed(problem, cand.params, new_params, fresh)),
        ]
        for name, params in checks:
            v = violation(problem, pos, params)
            if v <= tol:
                command = cand.input_at(t_now)
                return FallbackChoice(command, kind.value, name, cand, v, params, pos)
    return FallbackChoice(
        np.zeros(INPUT_DIM), Fallback.STOP.value, "none", None, np.inf, None, None
    )
