"""The polytope constraint ``A p <= b - margin`` at every MPC sample, as a ConstraintFactory.

Parameters: A (max_faces, 3) row-major, then b (max_faces,); unused rows are padded with
``0 . p <= pad`` (`SafePolytope.padded`), so the problem is built once for at most
``max_faces`` faces. Linear in the positions. World frame, metres. The polytope is the
percept's "sfc" part (`planners.sfc.perception.SFCPart`); the factory keeps no copy.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planners.mpc.constraints import ConstraintBlock, StepContext
from planners.sfc.polytope import DecompStatus, SafePolytope

__all__ = ["PolytopeConstraint"]


class PolytopeConstraint:
    """Keep every sample (knots and intermediate points) ``margin`` (m) inside the polytope
    of the percept's part ``part``; ``max_faces`` rows are reserved in the problem."""

    name = "polytope"

    def __init__(self, max_faces: int, margin: float, part: str = "sfc") -> None:
        if int(max_faces) != max_faces or max_faces < 1:
            raise ValueError(f"max_faces must be a positive integer, got {max_faces!r}")
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be >= 0 m, got {margin!r}")
        self.max_faces = int(max_faces)
        self.margin = float(margin)
        self.n_parameters = 4 * self.max_faces
        self.part = part

    def polytope(self, context: StepContext) -> SafePolytope | None:
        """The step's polytope (from the percept), or None if the part did not run."""
        sfc = context.parts.get(self.part)
        return None if sfc is None else sfc.polytope

    def build(self, positions, times, params) -> ConstraintBlock:
        k, m = self.max_faces, positions.shape[1]
        At = ca.reshape(params[: 3 * k], 3, k)  # column j = row j of A
        b = params[3 * k :]
        g = ca.reshape(ca.mtimes(At.T, positions) - ca.repmat(b, 1, m), k * m, 1)
        return ConstraintBlock(g, np.full(k * m, -np.inf), np.full(k * m, -self.margin))

    def numeric_parameters(self, context: StepContext) -> np.ndarray:
        poly = self.polytope(context)
        if poly is None or poly.status is DecompStatus.INFEASIBLE:  # the planner escapes
            A, b = np.zeros((self.max_faces, 3)), np.full(self.max_faces, 1e3)
        else:
            A, b = poly.padded(self.max_faces)
        return np.concatenate([A.reshape(-1), b])

    def region_margin(self, theta: np.ndarray, position: np.ndarray) -> float:
        """Margin (m) of `position` (3,) world inside the polytope with parameters `theta`
        ([A row-major, b]): min over faces of b - A p, positive inside (the safety monitor's
        measure, `planners.mpc.monitor`; the plan margin is not subtracted, as SH-MPC's
        `SHConstraint.region_margin`). Padded rows (0 . p <= pad) never bind."""
        theta = np.asarray(theta, dtype=float).reshape(-1)
        k = self.max_faces
        A, b = theta[: 3 * k].reshape(k, 3), theta[3 * k : 4 * k]
        return float(np.min(b - A @ np.asarray(position, dtype=float).reshape(3)))

    def describe(self, context: StepContext) -> dict:
        poly = self.polytope(context)
        if poly is None:
            return {}
        return {
            "region_status": poly.status.value,
            "polytope_faces": poly.n_faces,
            "polytope_decomp_faces": poly.n_decomp,
            "polytope_repaired": poly.n_repaired,
            "polytope_repair": poly.info.get("repair"),
        }
