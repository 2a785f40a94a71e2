"""The three ellipsoid collision constraints, as `planners.mpc.constraints` factories.

All three take the same inflated ellipsoids (an `EllipsoidSource`, K slots, nearest
first) and constrain every sample the MPC hands them (knots and intermediate points,
world frame, m). A slot without an obstacle has active = 0 and its rows read the
constant 1 >= 0 (harmless, never binding).

- `DisjunctiveConstraint` ("ellipsoid-disjunctive", after Castillo-Lopez et al., RA-L
  2020): outside the polytope of F tangent planes circumscribing the ellipsoid,
  i.e. max_i z_i >= 0 with z_i = n_i'(p - c) - b_i. The max is replaced by the smooth
  under-approximation

      g(p) = (1/alpha) log sum_i exp(alpha z_i) - log(F)/alpha  <=  max_i z_i,

  evaluated as m + (1/alpha) log sum_i exp(alpha (z_i - m)) - log(F)/alpha with m =
  max_i z_i (no overflow; the gradient is the softmax either way). g >= 0 implies
  max z >= 0, so the smooth constraint never admits a point inside the polytope;
  g -> max z as alpha grows (the gap is at most log(F)/alpha). Optional chance
  tightening for p ~ N(mu, Sigma): z_i = n_i'mu - b_i - kappa sqrt(n_i' Sigma n_i),
  kappa = Phi^-1(1 - delta), sufficient since P(or_i E_i) >= max_i P(E_i).
- `EllipsoidConstraint` ("ellipsoid-mpc"): (p - c)' E (p - c) - 1 >= 0.
- `TangentConstraint` ("ellipsoid-tangent", after Lin, Zhu and Alonso-Mora, ICRA
  2020): n_j' Omega^{1/2} (p_j - c) >= 1 with Omega^{1/2} = diag(1/a) R' and n_j the
  normalised Omega^{1/2} (pbar_j - c) at the previous plan's (shifted) sample pbar_j.
  Linear in p; every such half-space contains no point of the ellipsoid, so it is
  safe whatever pbar is.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.stats import norm

from planners.ellipsoid.geometry import Ellipsoid, face_directions, polytope_faces
from planners.ellipsoid.sources import EllipsoidSource
from planners.mpc.constraints import ConstraintBlock, StepContext

# An inactive slot's placeholder ellipsoid: a unit sphere 100 m under the drone.
_PARKED_DEPTH = 100.0


def smooth_max_margin(z: np.ndarray, alpha: float, axis: int = 0) -> np.ndarray:
    """Numpy (1/alpha) logsumexp(alpha z) - log(F)/alpha along `axis` (<= max z)."""
    z = np.asarray(z, dtype=float)
    m = np.max(z, axis=axis, keepdims=True)
    lse = m + np.log(np.sum(np.exp(alpha * (z - m)), axis=axis, keepdims=True)) / alpha
    return np.squeeze(lse, axis=axis) - np.log(z.shape[axis]) / alpha


def smooth_max_margin_casadi(Z, alpha: float):
    """CasADi version of `smooth_max_margin` over the rows of Z (F, M) -> (1, M)."""
    F = Z.shape[0]
    m = Z[0, :]
    for i in range(1, F):  # symbolic build, F <= 26
        m = ca.fmax(m, Z[i, :])
    s = ca.sum1(ca.exp(alpha * (Z - ca.repmat(m, F, 1))))
    return m + ca.log(s) / alpha - np.log(F) / alpha


class _EllipsoidFactory:
    """Shared slot handling: K slots of per-obstacle parameters plus an active flag."""

    name = "ellipsoid"
    per_obstacle = 0  # parameters per slot, excluding the active flag
    reads_previous_positions = True  # the tangent planes linearise at the last plan's samples

    def __init__(self, source: EllipsoidSource, clearance: float = 0.0) -> None:
        if not (np.isfinite(clearance) and clearance >= 0):
            raise ValueError(f"clearance must be >= 0 m, got {clearance!r}")
        self.source = source
        self.clearance = float(clearance)  # m beyond the agent radius (the planner's margins)
        self.K = int(source.max_obstacles)
        self.n_parameters = self.K * (self.per_obstacle + 1)
        self.part = "ellipsoids"  # the perception part whose output this factory reads

    def ellipsoids(self, context: StepContext) -> list[Ellipsoid]:
        """This step's ellipsoids: the perception part's output, else from the source."""
        ells = context.parts.get(self.part)
        return self.source.ellipsoids(context, self.clearance) if ells is None else ells

    def _slot(self, params, k):
        n = self.per_obstacle + 1
        block = params[k * n : (k + 1) * n]
        return block[: self.per_obstacle], block[self.per_obstacle]

    def _slot_expr(self, positions, times, theta):  # (1, M) margin, >= 0 is safe
        raise NotImplementedError

    def _slot_numbers(self, e: Ellipsoid, context: StepContext) -> np.ndarray:
        raise NotImplementedError

    def build(self, positions, times, params) -> ConstraintBlock:
        m = positions.shape[1]
        rows = []
        for k in range(self.K):
            theta, active = self._slot(params, k)
            g = self._slot_expr(positions, times, theta)
            rows.append((active * g + (1 - active)).T)
        g = ca.vertcat(*rows)
        return ConstraintBlock(g, np.zeros(self.K * m), np.full(self.K * m, np.inf))

    def numeric_parameters(self, context: StepContext) -> np.ndarray:
        ells = self.ellipsoids(context)
        x = np.asarray(context.x0, dtype=float)[0:3]
        parked = Ellipsoid(x - np.array([0.0, 0.0, _PARKED_DEPTH]), np.eye(3), np.ones(3))
        out = []
        for k in range(self.K):
            active = k < len(ells)
            e = ells[k] if active else parked
            out += [self._slot_numbers(e, context), [1.0 if active else 0.0]]
        return np.concatenate(out)

    def describe(self, context: StepContext) -> dict:
        ells = self.ellipsoids(context)
        x = np.asarray(context.x0, dtype=float)[0:3]
        nearest = min((float(e.radial_distance(x)[0]) for e in ells), default=np.inf)
        return {"n_ellipsoids": len(ells), "nearest_ellipsoid_m": nearest}


class EllipsoidConstraint(_EllipsoidFactory):
    """(p - c)' E (p - c) >= 1 at every sample. Slot parameters: c (3), Omega^{1/2} (9)."""

    name = "ellipsoid"
    per_obstacle = 12

    def _slot_expr(self, positions, times, theta):
        c, W = theta[0:3], ca.reshape(theta[3:12], 3, 3)
        d = W @ (positions - ca.repmat(c, 1, positions.shape[1]))
        return ca.sum1(d * d) - 1

    def _slot_numbers(self, e, context):
        return np.concatenate([e.center, e.omega_sqrt.reshape(-1, order="F")])


class TangentConstraint(_EllipsoidFactory):
    """Half-spaces a_j'p_j >= b_j from the previous plan (Lin et al.). Linear.

    Slot parameters: a (3, M) then b (M,), with a_j = Omega^{1/2}' n_j, b_j = 1 + a_j'c.
    `n_samples` (M) must equal the MPC's number of constrained samples.
    """

    name = "ellipsoid-tangent"

    def __init__(self, source: EllipsoidSource, n_samples: int, clearance: float = 0.0) -> None:
        self.M = int(n_samples)
        self.per_obstacle = 4 * self.M
        super().__init__(source, clearance)

    def _slot_expr(self, positions, times, theta):
        if positions.shape[1] != self.M:
            raise ValueError(f"built for {self.M} samples, got {positions.shape[1]}")
        a = ca.reshape(theta[0 : 3 * self.M], 3, self.M)
        b = theta[3 * self.M : 4 * self.M].T
        return ca.sum1(a * positions) - b

    def _slot_numbers(self, e, context):
        prev = context.previous_positions
        x = np.asarray(context.x0, dtype=float)[0:3]
        pbar = np.tile(x, (self.M, 1)) if prev is None else np.asarray(prev, float).reshape(-1, 3)
        if pbar.shape != (self.M, 3):
            raise ValueError(f"previous_positions must be ({self.M}, 3), got {pbar.shape}")
        W = e.omega_sqrt
        d = (pbar - e.center) @ W.T  # (M, 3) in the unit-ball frame
        nrm = np.linalg.norm(d, axis=1, keepdims=True)
        # At the centre the direction is undefined: any unit vector gives a valid half-space.
        n = np.where(nrm > 1e-9, d / np.maximum(nrm, 1e-9), np.array([1.0, 0.0, 0.0]))
        a = n @ W  # rows a_j' = n_j' W
        b = 1.0 + a @ e.center
        return np.concatenate([a.T.reshape(-1, order="F"), b])


class DisjunctiveConstraint(_EllipsoidFactory):
    """Smooth disjunction over the faces of a polytope around each ellipsoid (Castillo-Lopez).

    alpha: smoothing sharpness (1/m); the constraint is conservative by at most
    log(F)/alpha metres. face_set: `geometry.FACE_SETS`. sigma: (3, 3) position
    covariance (m^2) or None (deterministic); delta: per-obstacle risk bound in (0, 0.5).
    Slot parameters: c (3), normals (F, 3) world, offsets b (F,) (tightening included).
    """

    name = "ellipsoid-disjunctive"

    def __init__(
        self,
        source: EllipsoidSource,
        alpha: float = 100.0,
        face_set: str = "box-edges",
        sigma=None,
        delta: float = 0.05,
        clearance: float = 0.0,
    ) -> None:
        if not (np.isfinite(alpha) and alpha > 0):
            raise ValueError(f"alpha must be > 0 (1/m), got {alpha!r}")
        if not (0.0 < delta < 0.5):
            raise ValueError(f"delta must be in (0, 0.5), got {delta!r}")
        self.alpha = float(alpha)
        self.directions = face_directions(face_set)
        self.F = len(self.directions)
        self.sigma = None if sigma is None else np.asarray(sigma, dtype=float).reshape(3, 3)
        if self.sigma is not None and (
            not np.allclose(self.sigma, self.sigma.T) or np.linalg.eigvalsh(self.sigma).min() < 0
        ):
            raise ValueError("sigma must be a symmetric positive semi-definite (3, 3) matrix")
        self.kappa = float(norm.ppf(1.0 - delta)) if self.sigma is not None else 0.0
        self.per_obstacle = 3 + 4 * self.F
        super().__init__(source, clearance)

    def _slot_expr(self, positions, times, theta):
        F = self.F
        c = theta[0:3]
        N = ca.reshape(theta[3 : 3 + 3 * F], F, 3)
        b = theta[3 + 3 * F : 3 + 4 * F]
        Z = N @ (positions - ca.repmat(c, 1, positions.shape[1])) - ca.repmat(
            b, 1, positions.shape[1]
        )
        return smooth_max_margin_casadi(Z, self.alpha)

    def faces(self, e: Ellipsoid) -> tuple[np.ndarray, np.ndarray]:
        """Normals (F, 3) and offsets (F,) relative to the centre, tightening included."""
        normals, offsets = polytope_faces(e, self.directions)
        if self.sigma is not None:
            offsets = offsets + self.kappa * np.sqrt(
                np.einsum("fi,ij,fj->f", normals, self.sigma, normals)
            )
        return normals, offsets

    def _slot_numbers(self, e, context):
        normals, offsets = self.faces(e)
        return np.concatenate([e.center, normals.reshape(-1, order="F"), offsets])
