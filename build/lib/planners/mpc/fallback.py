"""Safe fallback when the solvers fail: the rest of the last feasible plan, else stop.

The last accepted plan is a piecewise-constant input sequence U (N, 3) started
at time t_plan (s). At time t the remaining plan is U from t - t_plan on, then
zero velocity (a stop). It is replayed from the *current* state with the exact
model and re-checked against the new step's constraints; if it is still
admissible, its current input is used, else the command is a stop. Nothing
here raises in the control loop: any error means "stop".
"""

from __future__ import annotations

import enum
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
    """An accepted plan: inputs (N, 3) m/s, each held dt seconds, from time t_plan (s)."""

    inputs: np.ndarray
    dt: float
    t_plan: float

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
        idx = np.floor((t - self.t_plan) / self.dt + np.arange(n_steps) + 1e-9).astype(int)
        idx = np.clip(idx, 0, len(self.inputs) - 1)
        return np.asarray(self.inputs, dtype=float)[idx]


def replay(
    plan: Plan, k: float, tau: float, x0: np.ndarray, t_now: float, sample_times: np.ndarray
) -> np.ndarray:
    """Positions (M, 3) at t_now + sample_times following the plan's remaining inputs from x0.

    Exact for the piecewise-constant inputs (switches at the plan's own step times).
    """
    x0 = np.asarray(x0, dtype=float).reshape(STATE_DIM)
    sample_times = np.asarray(sample_times, dtype=float)
    # Breakpoints: the plan's switch instants after t_now, and every query time.
    switches = plan.t_plan + plan.dt * np.arange(1, len(plan.inputs) + 1) - t_now
    events = np.unique(np.concatenate([switches[switches > 0], sample_times]))
    events = events[events <= sample_times.max() + 1e-12]
    out = np.empty((len(sample_times), 3))
    x, t_prev = x0.copy(), 0.0
    for t_ev in events:  # a few dozen events at most
        u = plan.input_at(t_now + 0.5 * (t_prev + t_ev))
        A, B = transition(k, tau, t_ev - t_prev)
        x = A @ x + B @ u
        hit = np.isclose(sample_times, t_ev, atol=1e-12)
        out[hit] = x[:3]
        t_prev = t_ev
    return out
