"""Trace Forest seed 6 with sfc-mpc: seed6_trace.py BRAKING_TIME|none EVERY FIRST (sfc.braking_time,
"none" = the default; print every EVERY-th step and the FIRST ones): position, velocity, local goal,
fallback, solve ok, faces, repaired faces, the drone's slack in its polytope, command, status.
The sampling margin is off (sfc.margin_scale=0), as when forest31.md's seed-6 note was written."""

import sys

import numpy as np

from evaluation.rollout import RolloutConfig, run_episode
from planners.sfc_mpc import SFCPlanner

bt = None if sys.argv[1] == "none" else float(sys.argv[1])
caps = []
orig = SFCPlanner._act


def _act(self, i, obs):
    out = orig(self, i, obs)
    rec = self.last_record
    ctx = self.last_percept
    sfc = ctx.parts.get("sfc")
    s = np.asarray(obs["state"], float)
    poly = sfc.polytope
    caps.append(
        (
            s[:3].copy(),
            s[3:6].copy(),
            sfc.local_goal.copy(),
            rec.fallback,
            rec.success,
            poly.n_faces,
            float(poly.slack(s[None, :3])[0]),
            np.asarray(rec.command).copy(),
            poly.status.value,
            rec.info.get("polytope_repaired"),
        )
    )
    return out


SFCPlanner._act = _act
kw = {"sfc.margin_scale": 0.0} if bt is None else {"sfc.braking_time": bt, "sfc.margin_scale": 0.0}

cfg = RolloutConfig(planner_config=kw)
res = run_episode("Forest", "sfc-mpc", seed=6, config=cfg)
print(res.row()["success"], res.row()["stuck"], res.row()["steps"])
for i, c in enumerate(caps):
    if i % int(sys.argv[2]) == 0 or i < int(sys.argv[3]):
        p, v, g, fb, ok, nf, sl, u, st, nr = c
        print(
            i,
            np.round(p, 2),
            np.round(v, 2),
            "lg",
            np.round(g, 2),
            fb,
            ok,
            nf,
            nr,
            round(sl, 3),
            np.round(u, 2),
            st,
        )
