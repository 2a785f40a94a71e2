"""The closed-loop velocity model the MPC plans with, discretised exactly.

Per world axis the env's velocity controller responds to a velocity command u
(m/s) as `v_dot = (k u - v) / tau`, `p_dot = v` (see
`sh_gym.contract.ClosedLoopModel`). With u held constant over a step of length
`dt` (zero-order hold) the solution is exact:

    a(s)   = exp(-s / tau)
    v(s)   = a(s) v0 + k (1 - a(s)) u
    p(s)   = p0 + tau (1 - a(s)) v0 + k (s - tau (1 - a(s))) u

State x = [p (3), v (3)] (m, m/s, world frame), input u (3,) m/s, world frame.
Pure numpy; the matrices are used both numerically and inside CasADi graphs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

STATE_DIM = 6
INPUT_DIM = 3
POS = slice(0, 3)
VEL = slice(3, 6)


def axis_transition(k: float, tau: float, s: float) -> tuple[np.ndarray, np.ndarray]:
    """One axis, elapsed time `s` (s): (A (2, 2), B (2, 1)) mapping [p, v], u to [p, v] at s."""
    if not (k > 0 and tau > 0):
        raise ValueError(f"need k > 0 and tau > 0, got k={k}, tau={tau}")
    if s < 0:
        raise ValueError(f"elapsed time must be >= 0, got {s}")
    a = np.exp(-s / tau)
    A = np.array([[1.0, tau * (1.0 - a)], [0.0, a]])
    B = np.array([[k * (s - tau * (1.0 - a))], [k * (1.0 - a)]])
    return A, B


def transition(k: float, tau: float, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Three axes, elapsed time `s`: (A (6, 6), B (6, 3)) for x = [p, v] (axis-major blocks)."""
    A1, B1 = axis_transition(k, tau, s)
    eye = np.eye(3)
    # x = [p (3), v (3)]: block (i, j) of the per-axis matrix becomes M1[i, j] * I3.
    A = np.block([[A1[0, 0] * eye, A1[0, 1] * eye], [A1[1, 0] * eye, A1[1, 1] * eye]])
    B = np.vstack([B1[0, 0] * eye, B1[1, 0] * eye])
    return A, B


@dataclass(frozen=True)
class LinearModel:
    """Exact discretisation of the closed-loop model over a step `dt` (s).

    `A` (6, 6), `B` (6, 3): x_{t+1} = A x_t + B u_t. `fractions` (m,) in (0, 1)
    are the intermediate sample instants inside each step (as a fraction of
    dt); `A_mid` (m, 6, 6), `B_mid` (m, 6, 3) map (x_t, u_t) to the state at
    t + fraction * dt on the exact (curved) continuous trajectory.
    """

    k: float
    tau: float
    dt: float
    fractions: tuple[float, ...] = ()
    A: np.ndarray = field(init=False, repr=False)
    B: np.ndarray = field(init=False, repr=False)
    A_mid: np.ndarray = field(init=False, repr=False)
    B_mid: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (self.k > 0 and self.tau > 0 and self.dt > 0):
            raise ValueError(
                f"LinearModel needs k, tau, dt > 0, got k={self.k}, tau={self.tau}, dt={self.dt}"
            )
        fr = tuple(float(f) for f in self.fractions)
        if any(not (0.0 < f < 1.0) for f in fr) or list(fr) != sorted(set(fr)):
            raise ValueError(f"fractions must be increasing, distinct, in (0, 1); got {fr}")
        object.__setattr__(self, "fractions", fr)
        A, B = transition(self.k, self.tau, self.dt)
        mids = [transition(self.k, self.tau, f * self.dt) for f in fr]
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(
            self, "A_mid", np.array([m[0] for m in mids]).reshape(len(fr), STATE_DIM, STATE_DIM)
        )
        object.__setattr__(
            self, "B_mid", np.array([m[1] for m in mids]).reshape(len(fr), STATE_DIM, INPUT_DIM)
        )

    @classmethod
    def evenly_sampled(cls, k: float, tau: float, dt: float, n_intermediate: int) -> LinearModel:
        """A model with `n_intermediate` evenly spaced samples strictly inside each step."""
        if n_intermediate < 0:
            raise ValueError(f"n_intermediate must be >= 0, got {n_intermediate}")
        fr = tuple((i + 1) / (n_intermediate + 1) for i in range(n_intermediate))
        return cls(k=k, tau=tau, dt=dt, fractions=fr)

    def rollout(self, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """States (N + 1, 6) from x0 (6,) under inputs (N, 3), one row per knot."""
        x0 = np.asarray(x0, dtype=float).reshape(STATE_DIM)
        inputs = np.asarray(inputs, dtype=float).reshape(-1, INPUT_DIM)
        xs = np.empty((len(inputs) + 1, STATE_DIM))
        xs[0] = x0
        for t, u in enumerate(inputs):  # N is the horizon (a handful), not a data loop
            xs[t + 1] = self.A @ xs[t] + self.B @ u
        return xs

    def sample_positions(self, x0: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Positions (N * (m + 1), 3) at every constrained sample, in time order.

        Per step t: the m intermediate samples inside (t, t + 1), then knot t + 1.
        This is the order `planners.mpc.problem` hands positions to constraints.
        """
        xs = self.rollout(x0, inputs)
        inputs = np.asarray(inputs, dtype=float).reshape(-1, INPUT_DIM)
        mids = np.einsum("mij,tj->tmi", self.A_mid, xs[:-1]) + np.einsum(
            "mij,tj->tmi", self.B_mid, inputs
        )  # (N, m, 6)
        per_step = np.concatenate([mids[:, :, POS], xs[1:, None, POS]], axis=1)
        return per_step.reshape(-1, 3)

    def sample_times(self, n_steps: int) -> np.ndarray:
        """Times (s) after the current instant of the samples `sample_positions` returns."""
        per = np.array([*self.fractions, 1.0])
        return ((np.arange(n_steps)[:, None] + per[None, :]) * self.dt).reshape(-1)
