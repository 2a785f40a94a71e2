"""Spherical-harmonic free-space estimator (numpy, scipy, PIQP/DAQP; CasADi symbolics).

Frame: body-centred (agent centre at the origin), world-aligned axes, metres.

>>> est = SHFreeSpace(order=4, radius=radius_of_concern(), agent_radius=0.2)
>>> region = est.fit(points)            # (n, 3) cloud, no-hit rays at max range
>>> region.radius(dirs), region.contains(p), region.margin(p), region.casadi_radius(u)
"""

from planners.sh.basis import n_coefficients, real_sh, real_sh_angular, real_sh_casadi, sh_index
from planners.sh.estimator import Backend, Erosion, FreeDistances, SHFreeSpace
from planners.sh.fit import FitMethod, QPSolver
from planners.sh.preprocess import erode_geometric, erode_radial, radius_of_concern
from planners.sh.region import FitStatus, SHRegion
from planners.sh.sampling import fibonacci_sphere, gauss_sphere_quadrature

__all__ = [
    "Backend",
    "Erosion",
    "FitMethod",
    "FitStatus",
    "FreeDistances",
    "QPSolver",
    "SHFreeSpace",
    "SHRegion",
    "erode_geometric",
    "erode_radial",
    "fibonacci_sphere",
    "gauss_sphere_quadrature",
    "n_coefficients",
    "radius_of_concern",
    "real_sh",
    "real_sh_angular",
    "real_sh_casadi",
    "sh_index",
]


def __getattr__(name: str):
    """`planners.sh.SHShield` / `SHShieldWrapper`: the SH safety shield, which lives in
    `planners.shield` (it needs the MPC model and CasADi), imported on first use only."""
    if name in ("SHShield", "SHShieldWrapper"):
        from planners import shield

        return getattr(shield, name)
    raise AttributeError(f"module 'planners.sh' has no attribute {name!r}")
