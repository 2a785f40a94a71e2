"""The spherical-harmonic star-convex collision constraint, as a ConstraintFactory.

For each constrained sample p (world frame, m) and the region's centre p0 (the
drone's position at measurement time, where the region was fitted):

    d = p - p0,  rho = sqrt(d'd + eps^2),  u = d / rho
    g(p) = r_SH(u) - rho >= 0,   r_SH(u) = c' Y(u)

`rho >= |d|` makes this a (by at most eps) conservative version of
|p - p0| <= r_SH((p - p0)/|p - p0|) that stays smooth at p = p0 (the direction
u never divides by zero; its gradient is bounded by 1/eps). Parameters:
[c ((L+1)^2), p0 (3)]. `c` is the region the perception stage fitted this step
(`planners.perception.sh.SHRegionPart`, body-centred, world-aligned), read from
`context.parts[part]`: the factory keeps no state.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planners.mpc.constraints import ConstraintBlock, StepContext


def sh_radius_function(order: int, eps: float) -> ca.Function:
    """CasADi Function (d (3,1), c (n,1)) -> (g, r_SH) for one offset d from the centre."""
    from planners.sh import n_coefficients, real_sh_casadi

    d = ca.SX.sym("d", 3)
    c = ca.SX.sym("c", n_coefficients(order))
    rho = ca.sqrt(ca.dot(d, d) + eps**2)
    r = ca.dot(c, real_sh_casadi(order, d / rho))
    return ca.Function("sh_margin", [d, c], [r - rho, r], ["d", "c"], ["g", "r"])


class SHConstraint:
    """Star-convex SH constraint at every sample (knots and intermediate points).

    order: SH degree L. eps: smoothing length (m). part: the perception part whose
    output (a region with `.coefficients` ((L+1)^2,) and `.status`) this step's
    `context.parts[part]` holds (default "sh"). shrink (m): require r_SH - rho >= shrink,
    so plans stop short of the region's boundary. growth (m/s), growth_horizon (s): a
    sample t s ahead must keep growth * min(t, growth_horizon) more (radially), so that an
    obstacle moving towards the plan at up to `growth` since the scan has not reached it
    there (0, the default: a static world).
    """

    name = "sh"

    def __init__(
        self,
        order: int,
        *,
        eps: float = 1e-3,
        shrink: float = 0.0,
        growth: float = 0.0,
        growth_horizon: float = 0.5,
        part: str = "sh",
    ) -> None:
        from planners.sh import n_coefficients

        if not (np.isfinite(eps) and eps > 0):
            raise ValueError(f"eps must be > 0 m, got {eps!r}")
        self.order = int(order)
        self.eps = float(eps)
        if not (np.isfinite(shrink) and shrink >= 0):
            raise ValueError(f"shrink must be >= 0 m, got {shrink!r}")
        self.shrink = float(shrink)
        for name, value in (("growth", growth), ("growth_horizon", growth_horizon)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0, got {value!r}")
        self.growth, self.growth_horizon = float(growth), float(growth_horizon)
        self.n_coefficients = n_coefficients(self.order)
        self.n_parameters = self.n_coefficients + 3
        self.part = str(part)

    def build(self, positions, times, params) -> ConstraintBlock:
        c, p0 = params[: self.n_coefficients], params[self.n_coefficients :]
        m = positions.shape[1]
        margin = sh_radius_function(self.order, self.eps).map(m)
        d = positions - ca.repmat(p0, 1, m)
        g = margin(d, ca.repmat(c, 1, m))[0].T
        ahead = np.minimum(np.asarray(times, dtype=float), self.growth_horizon)
        return ConstraintBlock(g, self.shrink + self.growth * ahead, np.full(m, np.inf))

    def region(self, context: StepContext):
        """This step's region from the perception output (`KeyError` if it has none)."""
        try:
            return context.parts[self.part]
        except KeyError:
            raise KeyError(
                f"SHConstraint needs perception part {self.part!r}; the step has "
                f"{sorted(context.parts)}"
            ) from None

    def numeric_parameters(self, context: StepContext) -> np.ndarray:
        region = self.region(context)
        coeffs = np.asarray(region.coefficients, dtype=float).reshape(self.n_coefficients)
        return np.concatenate([coeffs, np.asarray(context.x0, dtype=float)[0:3]])

    def region_margin(self, theta: np.ndarray, position: np.ndarray) -> float:
        """Radial margin (m) of `position` (3,) world inside the region with parameters
        `theta` ([c, p0]): r_SH(u) - |p - p0|, u the unit direction (the safety monitor's
        measure, `planners.mpc.monitor`; the plan margins `shrink` and growth are not
        subtracted). At the centre itself: the smallest radius over the sphere samples."""
        from planners.sh import fibonacci_sphere, real_sh

        theta = np.asarray(theta, dtype=float)
        c, p0 = theta[: self.n_coefficients], theta[self.n_coefficients :]
        d = np.asarray(position, dtype=float).reshape(3) - p0
        dist = float(np.linalg.norm(d))
        if dist < 1e-9:
            return float(np.min(real_sh(self.order, fibonacci_sphere(200)) @ c))
        return float(real_sh(self.order, (d / dist)[None])[0] @ c) - dist

    def describe(self, context: StepContext) -> dict:
        region = context.parts.get(self.part)
        if region is None:
            return {}
        status = getattr(region, "status", None)
        times = getattr(region, "info", None) or {}
        out = {
            "region_status": getattr(status, "value", status),
            "region_n_infeasible": int(getattr(region, "n_infeasible", 0)),
            "region_n_invalid": int(getattr(region, "n_invalid", 0)),
        }
        # ms of the fit's two parts, erosion (`free_distances`) and the QP fit: wall clock
        # and this thread's CPU time
        for part, name in (("preprocess", "sh_erosion"), ("fit", "sh_fit")):
            for clock in ("", "_cpu"):
                if f"{part}{clock}_ms" in times:
                    out[f"{name}{clock}_ms"] = float(times[f"{part}{clock}_ms"])
        return out
