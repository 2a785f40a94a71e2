"""Power-law fits y = a x^b on log-log axes, with the exponent's uncertainty.

`power_law(x, y)` is ordinary least squares of log y on log x (natural logs). The
exponent's standard error is the OLS one (from the residual scatter about the line,
so it counts measurement noise and any curvature the power law misses), and the 95 %
interval uses Student's t with n - 2 degrees of freedom. Non-positive or non-finite
points are dropped (a log needs y > 0); fewer than two points give NaN, two points an
exponent with NaN uncertainty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PowerLawFit:
    """y = prefactor * x**exponent. stderr: standard error of the exponent; ci95: its
    95 % interval (low, high); n: points used; x_range: (min, max) of the x used."""

    exponent: float
    stderr: float
    ci95: tuple[float, float]
    prefactor: float
    n: int
    x_range: tuple[float, float]

    def predict(self, x) -> np.ndarray:
        return self.prefactor * np.asarray(x, dtype=float) ** self.exponent

    def text(self) -> str:
        """ "0.12 ± 0.05" (exponent ± standard error), or "n/a"."""
        if not math.isfinite(self.exponent):
            return "n/a"
        if not math.isfinite(self.stderr):
            return f"{self.exponent:.2f}"
        return f"{self.exponent:.2f} ± {self.stderr:.2f}"


def power_law(x, y) -> PowerLawFit:
    """Fit y = a x^b by least squares in log-log space (see the module docstring)."""
    from scipy import stats

    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"x and y must have the same length, got {x.size} and {y.size}")
    keep = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    x, y = x[keep], y[keep]
    nan = math.nan
    if x.size < 2 or np.ptp(x) == 0:
        return PowerLawFit(nan, nan, (nan, nan), nan, int(x.size), _range(x))
    lx, ly = np.log(x), np.log(y)
    res = stats.linregress(lx, ly)
    b, a = float(res.slope), math.exp(float(res.intercept))
    if x.size == 2:
        return PowerLawFit(b, nan, (nan, nan), a, 2, _range(x))
    se = float(res.stderr)
    t = float(stats.t.ppf(0.975, x.size - 2))
    return PowerLawFit(b, se, (b - t * se, b + t * se), a, int(x.size), _range(x))


def _range(x: np.ndarray) -> tuple[float, float]:
    return (float(x.min()), float(x.max())) if x.size else (math.nan, math.nan)
