"""The fitted star-convex free region ``{ d : |d| <= r_SH(d / |d|) }`` around the agent centre.

Frame: body-centred (the agent centre at the origin), world-aligned axes; metres. The region
bounds where the agent *centre* may go: the agent radius was already taken off by erosion.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planners.sh.basis import n_coefficients, real_sh, real_sh_angular, real_sh_casadi

__all__ = ["FitStatus", "SHRegion"]


class FitStatus(enum.Enum):
    """Outcome of a fit. Anything but ``OK`` comes with a documented fallback region.

    * ``OK``: the constrained least squares solved; the region obeys every constraint.
    * ``INFEASIBLE``: some eroded free distance ``d_i <= 0``: a measured point lies within
      the agent radius of the centre, so the agent already overlaps an (inflated) obstacle and
      no star-shaped region around the centre is clear. The region is radius 0 everywhere
      ("stop"); ``n_infeasible`` counts the blocked directions. (An "escape" region is not
      representable: the blocked directions form a hemisphere, and a degree-``L`` polynomial
      that vanishes on a hemisphere vanishes everywhere.) Use
      ``SHFreeSpace.escape_direction(region.scan)`` to back away instead (SH-MPC does).
    * ``DEGENERATE``: empty cloud, or some rays with non-finite / non-positive ranges. Invalid
      rays are dropped; with no valid ray at all the region is radius 0 everywhere ("stop").
    * ``SOLVER_FAILED``: the QP solver did not converge; the region is the largest sphere
      inside every constraint, ``min(min_i d_i, b)`` (always feasible).
    """

    OK = "ok"
    INFEASIBLE = "infeasible"
    DEGENERATE = "degenerate"
    SOLVER_FAILED = "solver_failed"


@dataclass(frozen=True)
class SHRegion:
    """A fitted SH region. ``coefficients[l**2 + l + m]`` multiplies ``Y_l^m`` (see basis.py).

    Attributes:
        coefficients: ``((order + 1)**2,)`` SH weights (metres).
        order: SH degree ``L``.
        status: :class:`FitStatus`.
        n_invalid: number of input rays dropped as invalid (NaN, inf, zero/negative range).
        n_infeasible: number of measured directions whose eroded free distance was ``<= 0``.
        objective: least-squares residual ``||A x - b||^2`` at the sphere points (m^2).
        iterations: working-set iterations (1 for the full QP).
        info: free-form diagnostics (solver name, timings), never needed for correctness.
        scan: the :class:`~planners.sh.estimator.FreeDistances` the fit used (directions in
            the region's frame, eroded free distances), or None; lets callers reuse the
            erosion instead of recomputing it.
    """

    coefficients: np.ndarray
    order: int
    status: FitStatus = FitStatus.OK
    n_invalid: int = 0
    n_infeasible: int = 0
    objective: float = math.nan
    iterations: int = 0
    info: dict[str, Any] = field(default_factory=dict, compare=False)
    scan: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        c = np.asarray(self.coefficients, dtype=np.float64).ravel()
        if c.size != n_coefficients(self.order):
            raise ValueError(f"need {n_coefficients(self.order)} coefficients, got {c.size}")
        c.setflags(write=False)
        object.__setattr__(self, "coefficients", c)

    @property
    def ok(self) -> bool:
        """True iff the fit solved with all eroded distances positive and all rays valid."""
        return self.status is FitStatus.OK

    @classmethod
    def sphere(cls, order: int, radius: float, status: FitStatus, **kw: Any) -> SHRegion:
        """A sphere of ``radius`` m (``x_0 = radius * sqrt(4 pi)``), e.g. as a fallback."""
        c = np.zeros(n_coefficients(order))
        c[0] = max(float(radius), 0.0) * math.sqrt(4.0 * math.pi)
        return cls(c, order, status, **kw)

    def radius(self, directions: np.ndarray) -> np.ndarray:
        """``r_SH(u)`` (m) at unit vectors ``(n, 3)``; ``(n,)``."""
        return real_sh(self.order, directions) @ self.coefficients

    def margin(self, points: np.ndarray) -> np.ndarray:
        """Signed radial margin ``r_SH(p/|p|) - |p|`` (m), positive inside; ``(n,)``.

        Measured along the ray through each point (not the Euclidean distance to the
        surface). The origin gets ``r_SH`` averaged over a few directions' sign, i.e. its
        margin is ``r_SH(+z)``.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        rho = np.linalg.norm(p, axis=1)
        u = np.where(rho[:, None] > 0.0, p / np.where(rho > 0.0, rho, 1.0)[:, None], 0.0)
        u[rho == 0.0] = (0.0, 0.0, 1.0)
        return self.radius(u) - rho

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean ``(n,)``: ``|p| <= r_SH(p/|p|)``."""
        return self.margin(points) >= 0.0

    def casadi_radius(self, u: Any) -> Any:
        """Symbolic ``r_SH(u)`` for a CasADi 3x1 unit vector ``u`` (coefficients as constants)."""
        import casadi as ca

        return ca.dot(ca.DM(self.coefficients), real_sh_casadi(self.order, u))

    def mesh(
        self, n_theta: int = 60, n_phi: int = 120
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Surface ``X, Y, Z`` arrays ``(n_theta, n_phi)`` for ``plot_surface`` (m)."""
        th = np.linspace(0.0, math.pi, n_theta)
        ph = np.linspace(0.0, 2.0 * math.pi, n_phi)
        t, p = np.meshgrid(th, ph, indexing="ij")
        r = (real_sh_angular(self.order, t.ravel(), p.ravel()) @ self.coefficients).reshape(t.shape)
        r = np.maximum(r, 0.0)
        return r * np.sin(t) * np.cos(p), r * np.sin(t) * np.sin(p), r * np.cos(t)

    def volume(self, n_theta: int = 40, n_phi: int = 80) -> float:
        """Region volume ``(1/3) int max(r_SH, 0)^3 dOmega`` (m^3), Gauss-Legendre quadrature."""
        from planners.sh.sampling import gauss_sphere_quadrature

        u, w = gauss_sphere_quadrature(n_theta, n_phi)
        return float(np.sum(w * np.maximum(self.radius(u), 0.0) ** 3) / 3.0)
