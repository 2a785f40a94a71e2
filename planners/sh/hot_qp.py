"""The fit's QP on prepared arrays: one DAQP workspace per ray pattern, hot-started.

For a fixed lidar pattern the fit's rows ``G = [C; A]`` (basis at the rays, basis at the
sphere points) and its cost ``P, c`` never change from scan to scan; only the upper bounds
``[d; b or sphere_upper]`` (m) do. `HotDAQP` therefore sets a `daqp.Model` up once per
pattern (DAQP's factorisation of ``P`` and its row scaling) and then per scan only updates
the bounds and re-solves, in C, starting from the previous scan's active set (DAQP keeps
its working set between solves). There is no Python loop over rounds: DAQP checks every
row itself. It solves the same full QP as ``FitMethod.FULL`` (exact up to the tolerance).
"""

from __future__ import annotations

import numpy as np

__all__ = ["HotDAQP"]


class HotDAQP:
    """DAQP workspaces for ``min 0.5 x'Px + c'x``, ``0 <= G x <= hi``, ``|x| <= h``.

    P (n, n), c (n,), A (N, n) the sphere rows, h (n,) the coefficient box; tol the primal
    feasibility tolerance (m). `solve(C, hi)` takes the pattern's rows ``C (m, n)`` (the
    same array object for the same pattern: workspaces are keyed by identity, at most
    `max_models` kept) and the upper bounds ``hi (m + N,)`` (m).
    """

    def __init__(
        self,
        P: np.ndarray,
        c: np.ndarray,
        A: np.ndarray,
        h: np.ndarray,
        tol: float,
        max_models: int = 2,
    ) -> None:
        self.P = np.ascontiguousarray(P, dtype=np.float64)
        self.c = np.ascontiguousarray(c, dtype=np.float64)
        self.A = np.ascontiguousarray(A, dtype=np.float64)
        self.h = np.asarray(h, dtype=np.float64)
        self.tol = float(tol)
        self.max_models = int(max_models)
        self._models: dict[int, tuple[np.ndarray, object, np.ndarray, np.ndarray]] = {}

    def _model(self, C: np.ndarray, hi: np.ndarray):
        import daqp

        key = id(C)
        entry = self._models.get(key)
        if entry is not None and entry[0] is C:
            return entry, False
        if len(self._models) >= self.max_models:
            self._models.pop(next(iter(self._models)))
        G = np.ascontiguousarray(np.concatenate([C, self.A], axis=0))
        bu = np.concatenate([self.h, hi])
        bl = np.concatenate([-self.h, np.zeros(hi.size)])
        model = daqp.Model()
        model.settings = {"primal_tol": self.tol * 0.1}
        flag, _ = model.setup(self.P, self.c, G, bu, bl, np.zeros(bu.size, dtype=np.int32))
        if flag < 0:
            # E.g. -6: more rows with lo == hi (free distance 0) than coefficients, which
            # DAQP's setup takes as an overdetermined set of equalities. The caller falls
            # back to the working set, which solves such scans exactly.
            return None, True
        entry = (C, model, bu, G)
        self._models[key] = entry
        return entry, True

    def reset(self) -> None:
        """Drop every workspace (the next solve sets up cold)."""
        self._models.clear()

    def solve(self, C: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray | None, int]:
        """Coefficients (None if DAQP failed, hot and then cold, or could not set up) and
        DAQP iterations. Never raises on data."""
        hi = np.asarray(hi, dtype=np.float64)
        entry, fresh = self._model(C, hi)
        if entry is None:
            return None, 0
        _, model, bu, _ = entry
        n = self.h.size
        if not fresh:
            bu[n:] = hi
            model.update(bupper=bu)
        x, _, flag, info = model.solve()
        iters = int(info.get("iterations", 0))
        if flag == 1 and x is not None:
            return np.array(x, dtype=np.float64), iters
        # A hot start that fails (e.g. cycling from a far-off active set): once more cold.
        self._models.pop(id(C), None)
        entry, _ = self._model(C, hi)
        if entry is None:
            return None, iters
        x, _, flag, info = entry[1].solve()
        iters += int(info.get("iterations", 0))
        if flag == 1 and x is not None:
            return np.array(x, dtype=np.float64), iters
        self._models.pop(id(C), None)
        return None, iters
