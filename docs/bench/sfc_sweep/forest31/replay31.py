"""Replay Forest seed 31 with sfc-mpc, capturing each step's polytope, hits, record."""
import pickle, sys, json, numpy as np
from planners.sfc_mpc import SFCPlanner
from evaluation.rollout import run_episode

caps = []
orig = SFCPlanner._act
def _act(self, i, obs):
    out = orig(self, i, obs)
    rec = self.last_record
    ctx = self.last_percept
    sfc = ctx.parts.get("sfc") if ctx is not None else None
    caps.append(dict(
        state=np.asarray(obs["state"], float).copy(),
        fallback=rec.fallback, status=rec.status, success=rec.success,
        violation=rec.violation, command=np.asarray(rec.command).copy(),
        checked=rec.info.get("fallback_checked"), info={k: v for k, v in rec.info.items() if k not in ("perception_ms",)},
        plan=None if rec.plan is None else np.asarray(rec.plan).copy(),
        A=None if sfc is None else sfc.polytope.A.copy(), b=None if sfc is None else sfc.polytope.b.copy(),
        pstatus=None if sfc is None else sfc.polytope.status.value, pinfo=None if sfc is None else dict(sfc.polytope.info),
        seed=None if sfc is None else sfc.seed.copy(), local_goal=None if sfc is None else sfc.local_goal.copy(),
        hits=None if ctx is None else (np.asarray(ctx.points)[np.asarray(ctx.hits, bool)] + np.asarray(obs["state"], float)[:3]),
        margin=rec.monitor_margin,
    ))
    return out
SFCPlanner._act = _act
res = run_episode("Forest", "sfc-mpc", seed=31)
print(res.row())
with open(sys.argv[1], "wb") as f:
    pickle.dump(dict(caps=caps, traj=res.trajectory, row=res.row()), f)
