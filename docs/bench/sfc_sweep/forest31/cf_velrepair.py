"""Counterfactual (not a fix): the repair leaves the drone keep_inside + tau*|v| inside."""
import sys, numpy as np
import planners.sfc.perception as sp
orig = sp.safe_polytope
def patched(points, position, seed_end, inflation, radius, keep_inside=0.0, **kw):
    return orig(points, position, seed_end, inflation, radius, keep_inside=keep_inside + patched.extra, **kw)
patched.extra = 0.0
sp.safe_polytope = patched
oc = sp.SFCPart.__call__
def call(self, percept):
    v = np.asarray(percept.x0[3:6], float); patched.extra = 0.4233 * float(np.linalg.norm(v)) * float(sys.argv[1])
    return oc(self, percept)
sp.SFCPart.__call__ = call
from evaluation.rollout import run_episode
for seed in [int(s) for s in sys.argv[2].split(",")]:
    r = run_episode("Forest", "sfc-mpc", seed=seed).row()
    print(seed, {k: r[k] for k in ("success", "collision", "stuck", "timeout", "steps", "min_clearance_m", "solver_failures", "fallbacks", "time_to_goal_s")}, flush=True)
