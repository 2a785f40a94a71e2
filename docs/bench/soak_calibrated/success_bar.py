"""Issue 15's success bar at the default config: seeds 0-49 of Forest, NarrowGap, Clutter and 0-9
of Window, Corridor (`sh-mpc`, 20 s time limit). Usage, from the repository root:

    PYTHONPATH=. .venv/bin/python docs/bench/soak_calibrated/success_bar.py 0 \
        Forest:0:50 NarrowGap:0:50 Clutter:0:50 Window:0:10 Corridor:0:10

The first argument is an angular margin scale to try (0: the default).
"""

import sys, time
from evaluation.rollout import run_episode, RolloutConfig

scale = float(sys.argv[1])
jobs = [(s, int(a), int(b)) for s, a, b in (x.split(":") for x in sys.argv[2:])]
cfg = RolloutConfig(
    planner_config={"sh": {"fit_options": {"margin_scale": scale}}} if scale > 0 else {},
    time_limit_s=20,
)
for sc, a, b in jobs:
    res = []
    t = time.time()
    for seed in range(a, b):
        r = run_episode(sc, "sh-mpc", seed, cfg)
        res.append(r)
    from collections import Counter

    c = Counter(
        "success"
        if r.success
        else "collision"
        if r.collision
        else "stuck"
        if r.stuck
        else "timeout"
        if r.timeout
        else ("error" if r.error else "other")
        for r in res
    )
    print(
        scale,
        sc,
        f"{a}-{b - 1}",
        dict(c),
        "min_clear %.3f" % min(r.min_clearance_m for r in res),
        "ttg %.2f" % (sum(r.time_to_goal_s for r in res if r.success) / max(1, c["success"])),
        "%.0fs" % (time.time() - t),
        flush=True,
    )
