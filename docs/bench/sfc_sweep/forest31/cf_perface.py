"""Counterfactual (not a fix): per-face braking room in the repair.

Every face the repair moves or adds leaves the drone keep_inside + tau * max(0, n . v)
inside (n its normal, v the drone's velocity), instead of keep_inside. Usage:
    cf_perface.py SCENARIO SEEDS(comma-separated)
"""
import sys
import numpy as np
import planners.sfc.polytope as P
import planners.sfc.perception as sp

TAU = 0.4233
state = {"v": np.zeros(3)}

def exclude_all(A, b, points, p0, inflation, keep_inside=0.0, dropped=None):
    v = state["v"]
    added = 0
    if points.shape[0] == 0:
        return A, b, added
    rel = points - p0; dist = np.linalg.norm(rel, axis=1); order = np.argsort(dist)
    rel, dist, pts = rel[order], dist[order], points[order]
    tol = 1e-9
    todo = P.excluded_distance(A, b, pts) < inflation - tol
    has_dropped = dropped is not None and dropped[0].shape[0] > 0
    while todo.any():
        i = int(np.argmax(todo))
        preferred = rel[i] / dist[i]
        if has_dropped:
            gap = dropped[0] @ pts[i] - dropped[1]; j = int(np.argmax(gap))
            if gap[j] >= -tol:
                preferred = dropped[0][j]
        c = inflation + keep_inside
        for _ in range(5):  # fixed point: the clearance depends on the normal
            n = P.tilted_normal(rel[i], preferred, c)
            need = inflation + keep_inside + TAU * max(0.0, float(n @ v))
            if n @ rel[i] >= need - 1e-9 or c >= dist[i]:
                break
            c = min(need, dist[i])
        off = float(n @ pts[i]) - inflation
        A = np.vstack([A, n[None]]); b = np.append(b, off); added += 1
        todo &= (pts @ n - off) < inflation - tol
    return A, b, added

import inspect
src = inspect.getsource(P.safe_polytope)
old = "bd_kept = np.maximum(bd, Ad @ p0 + keep_inside)"
assert old in src
src = src.replace(old, "bd_kept = np.maximum(bd, Ad @ p0 + keep_inside + TAU * np.maximum(0.0, Ad @ STATE['v']))")
ns = P.__dict__
ns["TAU"], ns["STATE"] = TAU, state
exec(src, ns)  # redefines P.safe_polytope (global lookups: P's namespace, so _exclude_all below)
safe_polytope = ns["safe_polytope"]
P._exclude_all = exclude_all
sp.safe_polytope = safe_polytope
oc = sp.SFCPart.__call__
def call(self, percept):
    state["v"] = np.asarray(percept.x0[3:6], float)
    return oc(self, percept)
sp.SFCPart.__call__ = call

from evaluation.rollout import run_episode
for seed in [int(s) for s in sys.argv[2].split(",")]:
    r = run_episode(sys.argv[1], "sfc-mpc", seed=seed).row()
    print(seed, {k: r[k] for k in ("success", "collision", "stuck", "timeout", "steps", "min_clearance_m", "solver_failures", "fallbacks", "time_to_goal_s")}, flush=True)
