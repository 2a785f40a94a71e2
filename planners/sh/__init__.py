"""Spherical-harmonic free-space estimator (numpy, scipy, PIQP/DAQP; CasADi symbolics)."""

from planners.sh.basis import n_coefficients, real_sh, real_sh_angular, real_sh_casadi, sh_index

__all__ = ["n_coefficients", "real_sh", "real_sh_angular", "real_sh_casadi", "sh_index"]
